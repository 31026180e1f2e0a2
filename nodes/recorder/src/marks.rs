//! A person's demonstration marks (`wgail demo start|end|abort`, served on `<ns>/mark_demo`):
//! which demonstration is open, and the EpisodeEvent each mark becomes. The events are the ones a
//! scripted operator publishes, so a person's demonstrations segment exactly like scripted ones.

use wgail_msgs::builtin_interfaces::Time;
use wgail_msgs::std_msgs::Header;
use wgail_msgs::{EpisodeEvent, MarkDemoRequest};

/// The demonstration a person has open.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenDemo {
    pub demo_id: String,
    pub operator_name: String,
}

#[derive(Debug, Default)]
pub struct Marks {
    open: Option<OpenDemo>,
}

impl Marks {
    pub fn open(&self) -> Option<&OpenDemo> {
        self.open.as_ref()
    }

    /// Checks a START and names its demonstration (`<operator>-<8 hex digits>` from `tag`), or
    /// says why it cannot start.
    pub fn check_start(&self, request: &MarkDemoRequest, tag: u32) -> Result<String, String> {
        if let Some(open) = &self.open {
            return Err(format!("demonstration {} is open: end or abort it first", open.demo_id));
        }
        let name = &request.operator_name;
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.') {
            return Err(format!("operator name '{name}': give one of letters, digits, '_' and '.'"));
        }
        if request.has_confidence && !(0.0..=1.0).contains(&request.confidence) {
            return Err(format!("confidence {} is not in [0, 1]", request.confidence));
        }
        Ok(format!("{name}-{tag:08x}"))
    }

    /// The START event of `demo_id`, which is open from now on.
    pub fn started(&mut self, request: &MarkDemoRequest, demo_id: String) -> EpisodeEvent {
        self.open = Some(OpenDemo { demo_id: demo_id.clone(), operator_name: request.operator_name.clone() });
        event(EpisodeEvent::START, demo_id, request)
    }

    /// Forgets the open demonstration, whose START could not be recorded.
    pub fn abandon(&mut self) {
        self.open = None;
    }

    /// The END or ABORT event of the open demonstration, which is closed from now on.
    pub fn close(&mut self, request: &MarkDemoRequest) -> Result<EpisodeEvent, String> {
        let what = if request.kind == MarkDemoRequest::END { "end" } else { "abort" };
        let open = self.open.take().ok_or_else(|| format!("no demonstration is open to {what}"))?;
        let request = MarkDemoRequest { operator_name: open.operator_name, ..request.clone() };
        Ok(event(request.kind, open.demo_id, &request))
    }
}

fn event(kind: u8, demo_id: String, request: &MarkDemoRequest) -> EpisodeEvent {
    EpisodeEvent {
        header: Header { stamp: Time::now(), frame_id: String::new() },
        kind,
        demo_id,
        operator_name: request.operator_name.clone(),
        has_confidence: request.has_confidence,
        confidence: request.confidence,
        note: request.note.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start(name: &str) -> MarkDemoRequest {
        MarkDemoRequest { kind: MarkDemoRequest::START, operator_name: name.into(), ..Default::default() }
    }

    #[test]
    fn one_demonstration_is_open_at_a_time_and_its_events_carry_the_operator() {
        let mut marks = Marks::default();
        let abort =
            MarkDemoRequest { kind: MarkDemoRequest::ABORT, note: "dropped the cup".into(), ..Default::default() };
        assert_eq!(marks.close(&abort).unwrap_err(), "no demonstration is open to abort");
        let request = MarkDemoRequest { has_confidence: true, confidence: 0.75, ..start("alice") };
        let id = marks.check_start(&request, 0xbeef).unwrap();
        assert_eq!(id, "alice-0000beef");
        let started = marks.started(&request, id.clone());
        assert_eq!((started.kind, started.confidence(), started.operator_name.as_str()), (0, Some(0.75), "alice"));
        let again = marks.check_start(&start("bob"), 1).unwrap_err();
        assert_eq!(again, "demonstration alice-0000beef is open: end or abort it first");
        let aborted = marks.close(&abort).unwrap();
        assert_eq!((aborted.kind, aborted.demo_id.as_str(), aborted.operator_name.as_str()), (2, id.as_str(), "alice"));
        assert_eq!(aborted.note, "dropped the cup");
        assert!(marks.open().is_none());
    }

    #[test]
    fn a_bad_start_says_what_is_wrong() {
        let marks = Marks::default();
        assert!(marks.check_start(&start(""), 1).unwrap_err().starts_with("operator name ''"));
        assert!(marks.check_start(&start("a b"), 1).unwrap_err().starts_with("operator name 'a b'"));
        let sure = MarkDemoRequest { has_confidence: true, confidence: 1.5, ..start("alice") };
        assert_eq!(marks.check_start(&sure, 1).unwrap_err(), "confidence 1.5 is not in [0, 1]");
    }
}
