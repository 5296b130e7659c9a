//! SIGINT/SIGTERM → a [`StopSignal`] count, on a tokio current-thread runtime of its own
//! (tokio runs everything that is not the tick).

use super::control_loop::StopSignal;

/// Installs SIGINT/SIGTERM handlers (before returning, so no signal is missed) and counts
/// each signal into `stop` on a background thread, printing `first` after the first signal
/// and `second` after every further one (on stderr).
///
/// # Errors
/// The runtime, the handlers or the thread could not be created.
pub fn watch(stop: StopSignal, first: &'static str, second: &'static str) -> std::io::Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let (mut int, mut term) = rt.block_on(async {
        use tokio::signal::unix::{SignalKind, signal};
        Ok::<_, std::io::Error>((
            signal(SignalKind::interrupt())?,
            signal(SignalKind::terminate())?,
        ))
    })?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            rt.block_on(async move {
                loop {
                    tokio::select! {
                        _ = int.recv() => {}
                        _ = term.recv() => {}
                    }
                    stop.raise();
                    eprintln!(
                        "\nprecess: {}",
                        if stop.count() == 1 { first } else { second }
                    );
                }
            })
        })?;
    Ok(())
}
