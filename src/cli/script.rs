//! A Python measuring script run as a child process that answers one JSON line for each `run`
//! line on its stdin (`bench/mitsuba/traversal_bench.py`, `mitsuba_bench.py --serve`). The
//! script loads its scene and compiles its kernels once; the caller times its own runs between
//! the script's, so the two sides alternate within seconds and a host whose speed drifts over
//! minutes slows both alike.

use serde_json::Value;
use std::io::{BufRead, BufReader, Lines, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

pub struct Script {
    name: &'static str,
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Lines<BufReader<ChildStdout>>,
}

impl Script {
    /// Starts `python3 script args…` and waits for its first JSON line (its "ready" answer).
    pub fn start(name: &'static str, args: &mut Command) -> Result<(Self, Value), String> {
        let mut child = args
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run python3 for {name}: {e}"))?;
        let stdin = child.stdin.take().ok_or(format!("no pipe to {name}"))?;
        let stdout = child.stdout.take().ok_or(format!("no pipe from {name}"))?;
        let mut script = Script {
            name,
            child,
            stdin: Some(stdin),
            lines: BufReader::new(stdout).lines(),
        };
        match script.next_json() {
            Ok(ready) => Ok((script, ready)),
            Err(e) => Err(format!("{e} ({:?})", script.child.wait())),
        }
    }

    /// One timed round of the script's: its answer.
    pub fn run(&mut self) -> Result<Value, String> {
        let name = self.name;
        let stdin = self.stdin.as_mut().ok_or(format!("{name}: stdin closed"))?;
        writeln!(stdin, "run")
            .and_then(|_| stdin.flush())
            .map_err(|e| format!("writing to {name}: {e}"))?;
        self.next_json()
    }

    /// Closes its stdin; with `last_answer`, reads the one JSON line it writes then; waits for
    /// it to exit.
    pub fn finish(mut self, last_answer: bool) -> Result<Option<Value>, String> {
        drop(self.stdin.take());
        let answer = if last_answer {
            Some(self.next_json()?)
        } else {
            None
        };
        let status = self.child.wait().map_err(|e| e.to_string())?;
        if !status.success() {
            return Err(format!("{} failed ({status})", self.name));
        }
        Ok(answer)
    }

    fn next_json(&mut self) -> Result<Value, String> {
        // Lines that are not JSON (a log message from Mitsuba) are passed over; the last is
        // shown if no answer follows.
        let mut other = String::new();
        for line in self.lines.by_ref() {
            let line = line.map_err(|e| format!("reading {}: {e}", self.name))?;
            match serde_json::from_str::<Value>(&line) {
                Ok(v) => return Ok(v),
                Err(_) => other = line,
            }
        }
        Err(format!(
            "{} stopped without an answer (is `pip install mitsuba numpy` done? see bench/mitsuba/README.md); its last line: {other:?}",
            self.name
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shell stand-in for the Python scripts: a log line, its ready answer, one answer per
    /// `run` (counting them), other lines ignored, and a last answer at the end of stdin.
    fn counter() -> Command {
        let mut c = Command::new("sh");
        c.arg("-c").arg(
            r#"echo 'a log line'; echo '{"ready": true}'; n=0;
               while read l; do [ "$l" = run ] || continue; n=$((n+1)); echo "{\"round\": $n}"; done;
               echo "{\"rounds\": $n}""#,
        );
        c
    }

    #[test]
    fn answers_come_one_a_run_past_log_lines_and_the_last_after_stdin_closes() {
        let (mut s, ready) = Script::start("counter", &mut counter()).unwrap();
        assert_eq!(ready["ready"], true);
        for n in 1..=3 {
            assert_eq!(s.run().unwrap()["round"], n);
        }
        assert_eq!(s.finish(true).unwrap().unwrap()["rounds"], 3);
    }

    #[test]
    fn a_script_that_stops_without_answering_is_an_error_naming_it() {
        let mut c = Command::new("sh");
        c.arg("-c")
            .arg("echo 'Traceback: no module named mitsuba'; exit 1");
        let e = Script::start("fake_bench.py", &mut c).err().unwrap();
        assert!(e.contains("fake_bench.py stopped without an answer"), "{e}");
        assert!(e.contains("no module named mitsuba"), "{e}");
        let mut c = Command::new("sh");
        c.arg("-c").arg(r#"echo '{"ready": true}'; exit 3"#);
        let (s, _) = Script::start("fake_bench.py", &mut c).unwrap();
        let e = s.finish(false).unwrap_err();
        assert!(e.contains("fake_bench.py failed"), "{e}");
    }
}
