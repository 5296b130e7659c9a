//! The code's shape (docs/architecture.md): no function in `src/` or `hil-sim/src/` is
//! longer than [`MAX_LINES`] lines, from the line of its `fn` to the line of its closing
//! brace. Read from the source itself: comments, strings (raw strings too) and character
//! literals are blanked first, so a brace inside one does not count.

/// The longest a function may be, in lines (its signature and closing brace included).
const MAX_LINES: usize = 120;

/// One function found in a file: where its `fn` stands and how many lines it spans.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct FnSpan {
    name: String,
    /// 1-based line of the `fn` keyword.
    line: usize,
    /// Lines from the `fn` line to the closing brace, both included.
    lines: usize,
}

/// `text` with every comment, string literal and character literal replaced by spaces
/// (newlines kept, so line numbers stay), lifetimes and labels left as they are.
fn blank_literals(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |out: &mut String, c: char| out.push(if c == '\n' { '\n' } else { ' ' });
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        let at_token_start = i == 0 || !ident(chars[i - 1]);
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                blank(&mut out, chars[i]);
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            // Block comments nest.
            let mut depth = 0usize;
            loop {
                match (chars.get(i), chars.get(i + 1)) {
                    (Some('/'), Some('*')) => {
                        depth += 1;
                        out.push_str("  ");
                        i += 2;
                    }
                    (Some('*'), Some('/')) => {
                        depth -= 1;
                        out.push_str("  ");
                        i += 2;
                        if depth == 0 {
                            break;
                        }
                    }
                    (Some(&c), _) => {
                        blank(&mut out, c);
                        i += 1;
                    }
                    (None, _) => break,
                }
            }
        } else if let Some(len) = at_token_start
            .then(|| raw_string_len(&chars[i..]))
            .flatten()
        {
            for &c in &chars[i..i + len] {
                blank(&mut out, c);
            }
            i += len;
        } else if c == '"' {
            blank(&mut out, c);
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' && i + 1 < chars.len() {
                    blank(&mut out, chars[i]);
                    i += 1;
                }
                blank(&mut out, chars[i]);
                i += 1;
            }
            if i < chars.len() {
                blank(&mut out, chars[i]);
                i += 1;
            }
        } else if c == '\''
            && let Some(len) = char_literal_len(&chars[i..])
        {
            for &c in &chars[i..i + len] {
                blank(&mut out, c);
            }
            i += len;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// The length in chars of a raw string literal (`r"…"`, `r#"…"#`, `br##"…"##`, `cr"…"`)
/// starting at `s[0]`, or `None` if none starts there (`r#ident` is a raw identifier).
fn raw_string_len(s: &[char]) -> Option<usize> {
    let mut i = match s {
        ['r', ..] => 1,
        ['b' | 'c', 'r', ..] => 2,
        _ => return None,
    };
    let hashes = s[i..].iter().take_while(|&&c| c == '#').count();
    i += hashes;
    if s.get(i) != Some(&'"') {
        return None;
    }
    i += 1;
    while i < s.len() {
        if s[i] == '"'
            && s[i + 1..]
                .iter()
                .take(hashes)
                .filter(|&&c| c == '#')
                .count()
                == hashes
        {
            return Some(i + 1 + hashes);
        }
        i += 1;
    }
    Some(s.len())
}

/// The length in chars of a character literal (`'x'`, `'\n'`, `'\u{7f}'`, `'{'`) starting at
/// `s[0] == '\''`, or `None` for a lifetime or a label (`'a`, `'outer:`).
fn char_literal_len(s: &[char]) -> Option<usize> {
    match s {
        ['\'', '\\', rest @ ..] => rest.iter().position(|&c| c == '\'').map(|p| p + 3),
        ['\'', _, '\'', ..] => Some(3),
        _ => None,
    }
}

/// Every function with a body in `source`, with the line of its `fn` and its length.
/// Declarations without a body (`fn f();` in a trait) and `fn(…)` pointer types are not
/// functions here.
fn functions(source: &str) -> Vec<FnSpan> {
    let code: Vec<char> = blank_literals(source).chars().collect();
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut line_at = Vec::with_capacity(code.len());
    let mut line = 1;
    for &c in &code {
        line_at.push(line);
        if c == '\n' {
            line += 1;
        }
    }
    let mut spans = Vec::new();
    for i in 0..code.len() {
        let is_fn = code[i..].starts_with(&['f', 'n'])
            && (i == 0 || !ident(code[i - 1]))
            && code.get(i + 2).is_some_and(|c| c.is_whitespace());
        if !is_fn {
            continue;
        }
        let mut j = i + 2;
        while code.get(j).is_some_and(|c| c.is_whitespace()) {
            j += 1;
        }
        let name: String = code[j..].iter().take_while(|&&c| ident(c)).collect();
        if name.is_empty() {
            continue;
        }
        // The body opens at the first `{` outside parentheses and brackets (`-> [u8; 3]`
        // holds a `;`); a `;` before it ends a declaration.
        let mut nesting = 0i32;
        let mut open = None;
        for (k, &c) in code.iter().enumerate().skip(j) {
            match c {
                '(' | '[' => nesting += 1,
                ')' | ']' => nesting -= 1,
                ';' if nesting == 0 => break,
                '{' if nesting == 0 => {
                    open = Some(k);
                    break;
                }
                _ => {}
            }
        }
        let Some(open) = open else { continue };
        let mut depth = 0usize;
        let close = code[open..].iter().position(|&c| {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                _ => {}
            }
            depth == 0
        });
        let end = close.map_or(code.len() - 1, |p| open + p);
        spans.push(FnSpan {
            name,
            line: line_at[i],
            lines: line_at[end] - line_at[i] + 1,
        });
    }
    spans
}

/// Every function of `src/` and `hil-sim/src/` as `(file relative to the repo, span)`,
/// longest first.
fn all_functions() -> Vec<(String, FnSpan)> {
    let root = crate::common::repo("");
    let mut files = crate::common::rust_files(&root.join("src"));
    files.extend(crate::common::rust_files(&root.join("hil-sim/src")));
    let mut all: Vec<(String, FnSpan)> = files
        .iter()
        .flat_map(|file| {
            let rel = file.strip_prefix(&root).unwrap().display().to_string();
            functions(&std::fs::read_to_string(file).unwrap())
                .into_iter()
                .map(move |span| (rel.clone(), span))
        })
        .collect();
    all.sort_by(|a, b| b.1.lines.cmp(&a.1.lines).then_with(|| a.cmp(b)));
    all
}

fn describe((file, span): &(String, FnSpan)) -> String {
    format!(
        "{file}:{} fn {} ({} lines)",
        span.line, span.name, span.lines
    )
}

/// The functions of `all` longer than [`MAX_LINES`], described.
fn over_the_limit(all: &[(String, FnSpan)]) -> Vec<String> {
    all.iter()
        .filter(|(_, s)| s.lines > MAX_LINES)
        .map(describe)
        .collect()
}

#[test]
fn no_function_is_longer_than_the_limit() {
    let all = all_functions();
    assert!(
        all.len() > 1000,
        "only {} functions read: the reader is broken",
        all.len()
    );
    let longest: Vec<String> = all.iter().take(5).map(describe).collect();
    println!("the longest functions:\n{}", longest.join("\n"));
    let long = over_the_limit(&all);
    assert!(
        long.is_empty(),
        "functions longer than {MAX_LINES} lines (split them along their responsibilities):\n{}",
        long.join("\n")
    );
}

/// The check can fail: a synthetic function of 130 lines is reported with its file, line
/// and length; one of 120 is not.
#[test]
fn negative_control_a_long_function_is_found() {
    let synthetic = |body_lines: usize| {
        let mut src = String::from("/// doc\nfn long_one(x: [u8; 3]) -> u8 {\n");
        for k in 0..body_lines {
            src.push_str(&format!("    let _v{k} = x[0];\n"));
        }
        src.push_str("    0\n}\n");
        functions(&src)
            .into_iter()
            .map(|span| ("synthetic.rs".to_owned(), span))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        over_the_limit(&synthetic(127)),
        ["synthetic.rs:2 fn long_one (130 lines)"]
    );
    assert_eq!(synthetic(117)[0].1.lines, 120);
    assert!(over_the_limit(&synthetic(117)).is_empty());
}

/// Braces, `fn` and `;` inside strings (an escaped quote too), raw strings (with a `"#`
/// inside `r##"…"##`), byte strings, character literals, line and nested block comments do
/// not count; a label is not a character literal, a `fn(…)` pointer type and a raw
/// identifier are no function, a trait's declaration without a body is none either.
#[test]
fn literals_and_comments_do_not_count() {
    let lines = [
        "fn a() {",
        r#"    let s = "} fn fake() { \" }";"#,
        r###"    let r = r#"}"# ; let q = br"{"; let h = r##"} "# {"##;"###,
        r"    let c = '}'; let e = '\''; let o = '{'; let u = '\u{7b}';",
        "    // } fn in_comment() {",
        "    /* } /* nested { */ } */",
        "    'outer: loop { break 'outer; }",
        "    let f: fn(u8) -> u8 = |x| x;",
        "    fn inner<'a>(x: &'a str) -> &'a str { x }",
        "    let r#type = 1;",
        "}",
        "trait T { fn decl(&self); fn with_default(&self) {",
        "}",
        "}",
    ];
    let found: Vec<(String, usize, usize)> = functions(&lines.join("\n"))
        .into_iter()
        .map(|s| (s.name, s.line, s.lines))
        .collect();
    assert_eq!(
        found,
        [
            ("a".to_owned(), 1, 11),
            ("inner".to_owned(), 9, 1),
            ("with_default".to_owned(), 12, 2),
        ]
    );
}
