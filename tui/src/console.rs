//! The one loop that owns the terminal and all I/O: keys, a tick and the
//! monitor's actions in; frames out.

use std::time::{Duration, Instant};

use crossterm::event::{Event, EventStream};
use ratatui::DefaultTerminal;
use tokio::sync::mpsc;
use tokio_stream::StreamExt;

use crate::app::{Action, App, update};
use crate::monitor::Watch;
use crate::{input, view};

/// How often the screen is redrawn without news (the reconnect countdown).
const TICK: Duration = Duration::from_millis(250);

#[derive(Debug, thiserror::Error)]
pub enum ConsoleError {
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
}

/// Runs the console until `q` or Ctrl-C, watching the daemon as `watch`
/// says; the terminal is restored however it ends (a panic included:
/// ratatui's hook restores it first).
pub async fn run(watch: Watch) -> Result<(), ConsoleError> {
    let app = App::new(watch.target.addr.clone());
    let (actions, received) = mpsc::channel(16);
    let monitor = tokio::spawn(watch.run(actions));
    let result = match ratatui::try_init() {
        Ok(mut terminal) => event_loop(&mut terminal, app, received).await,
        Err(e) => Err(e),
    };
    // Also after a failed init, which may have left raw mode on.
    ratatui::restore();
    monitor.abort();
    Ok(result?)
}

async fn event_loop(
    terminal: &mut DefaultTerminal,
    mut app: App,
    mut received: mpsc::Receiver<Action>,
) -> std::io::Result<()> {
    let mut keys = EventStream::new();
    let mut tick = tokio::time::interval(TICK);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last_tick = Instant::now();
    while !app.quit {
        terminal.draw(|frame| view::draw(frame, &app))?;
        let action = tokio::select! {
            event = keys.next() => match event {
                Some(Ok(Event::Key(key))) => input::action(key),
                // A resize is drawn at the top of the loop.
                Some(Ok(_)) => None,
                Some(Err(e)) => return Err(e),
                None => Some(Action::Quit),
            },
            _ = tick.tick() => {
                let now = Instant::now();
                Some(Action::Tick(now - std::mem::replace(&mut last_tick, now)))
            }
            Some(action) = received.recv() => Some(action),
        };
        if let Some(action) = action {
            update(&mut app, action);
        }
    }
    Ok(())
}
