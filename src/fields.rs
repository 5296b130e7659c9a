//! One field list, two structs: the declarative macros that let a domain type (the model's
//! [`ShellSample`](crate::model::ShellSample), the servo's
//! [`ServoTick`](crate::control::ServoTick)) and the log message built from it
//! ([`ShellState`](crate::log::ShellState), [`ServoState`](crate::log::ServoState)) share
//! their fields by definition instead of by a copied mirror.
//!
//! A domain type lists its shared fields once, in a `*_fields!` macro beside it, with the
//! docs the log's schema carries. That macro hands the list to another macro, between tokens
//! the caller gives: `list!(then, { before }, { after })` expands to
//! `then! { before { fields } after }`. The domain type itself is
//! [`fields_struct!`](crate::fields_struct) of that list with its own extra fields; the log
//! message is [`log_message!`](crate::log_message)'s `from` form (its time and extra fields
//! around the list, its fast JSON encoder, and `from_parts` copying the list's fields from
//! the domain value). Nothing depends on the log here: the domain modules use only this
//! file.

/// A struct of `lead` fields, a shared field list and `trail` fields, in that order:
/// `fields_struct! { #[attrs] pub struct Name { lead } { list } { trail } }`.
#[macro_export]
#[doc(hidden)]
macro_rules! fields_struct {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $( $(#[$lmeta:meta])* $lvis:vis $lead:ident : $lty:ty ),* $(,)?
        } {
            $( $(#[$fmeta:meta])* $fvis:vis $field:ident : $fty:ty ),* $(,)?
        } {
            $( $(#[$tmeta:meta])* $tvis:vis $trail:ident : $tty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $( $(#[$lmeta])* $lvis $lead: $lty, )*
            $( $(#[$fmeta])* $fvis $field: $fty, )*
            $( $(#[$tmeta])* $tvis $trail: $tty, )*
        }
    };
}
