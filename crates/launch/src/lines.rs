//! Child output as lines: a reader thread per pipe, splitting on '\n' and on '\r' so a
//! progress bar's redraws arrive as separate lines instead of one huge one.

use std::io::Read;
use std::sync::mpsc::Sender;

/// What a reader thread tells the supervisor about one pipe of one node.
pub(crate) enum Event {
    Line {
        node: usize,
        text: String,
    },
    /// The pipe reached end of file (or failed): no more lines will come from it.
    Closed {
        node: usize,
    },
}

/// Splits a byte stream into lines at '\n' or '\r', dropping empty ones (as from "\r\n").
#[derive(Default)]
struct LineSplitter {
    partial: Vec<u8>,
}

impl LineSplitter {
    /// Feeds a chunk and returns the lines it completed.
    fn push(&mut self, chunk: &[u8]) -> Vec<String> {
        let mut lines = Vec::new();
        for &byte in chunk {
            if byte == b'\n' || byte == b'\r' {
                lines.extend(self.take());
            } else {
                self.partial.push(byte);
            }
        }
        lines
    }

    /// The unterminated rest at end of file, if any.
    fn take(&mut self) -> Option<String> {
        let line = (!self.partial.is_empty()).then(|| String::from_utf8_lossy(&self.partial).into_owned());
        self.partial.clear();
        line
    }
}

/// Reads `pipe` to its end on a new thread, sending each line and then `Closed`.
pub(crate) fn forward(node: usize, mut pipe: impl Read + Send + 'static, events: Sender<Event>) {
    std::thread::spawn(move || {
        let mut splitter = LineSplitter::default();
        let mut buffer = [0u8; 8192];
        loop {
            let lines = match pipe.read(&mut buffer) {
                Ok(0) => break,
                Ok(count) => splitter.push(&buffer[..count]),
                Err(error) if error.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(_) => break,
            };
            for text in lines {
                if events.send(Event::Line { node, text }).is_err() {
                    return;
                }
            }
        }
        if let Some(text) = splitter.take() {
            let _ = events.send(Event::Line { node, text });
        }
        let _ = events.send(Event::Closed { node });
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_on_newline_and_carriage_return_across_chunks() {
        let mut splitter = LineSplitter::default();
        assert_eq!(splitter.push(b"10%\r20"), vec!["10%"]);
        assert_eq!(splitter.push(b"%\r\ndone\nta"), vec!["20%", "done"]);
        assert_eq!(splitter.push(b"il \xff"), Vec::<String>::new());
        assert_eq!(splitter.take().as_deref(), Some("tail \u{fffd}"));
        assert_eq!(splitter.take(), None);
    }
}
