//! Requests from ROS 2: a line on `/fofpid/request` is a fofpidctl command line for the
//! live-operations subcommands, carried out by `fofpidctl` itself against the bridge's
//! namespace, so a refusal comes back in fofpidd's own words. What a request may do is
//! checked here first: only these subcommands, only their flags that read or change the run
//! (none that writes a file), one word at most 256 bytes, 32 words.

/// The subcommands a request may name, each with the flags it may carry (a flag's value is
/// the next word, unless listed in `SWITCHES`).
const ALLOWED: &[(&str, &[&str])] = &[
    ("status", &["--json"]),
    (
        "switch",
        &[
            "--controller",
            "--gains",
            "--at",
            "--transfer",
            "--ramp-periods",
            "--timeout",
            "--json",
        ],
    ),
    ("set", &["--joint", "--at", "--timeout", "--json"]),
    ("stop", &[]),
    (
        "run",
        &[
            "--controller",
            "--gains",
            "--scenario",
            "--sync",
            "--pace",
            "--duration",
            "--json",
        ],
    ),
];

/// Flags without a value.
const SWITCHES: &[&str] = &["--json"];

const MAX_WORDS: usize = 32;
const MAX_WORD: usize = 256;

/// A request, checked: the argument vector for `fofpidctl`, the namespace appended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Request {
    pub subcommand: String,
    pub args: Vec<String>,
}

impl Request {
    /// Checks `line` and makes the request for `namespace`; `Err` says what is not allowed.
    pub fn parse(line: &str, namespace: &str) -> Result<Request, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        let Some((&sub, rest)) = words.split_first() else {
            return Err(format!("an empty request; the requests: {}", names()));
        };
        if words.len() > MAX_WORDS || words.iter().any(|w| w.len() > MAX_WORD) {
            return Err(format!(
                "a request has at most {MAX_WORDS} words of at most {MAX_WORD} bytes"
            ));
        }
        let Some((_, flags)) = ALLOWED.iter().find(|(n, _)| *n == sub) else {
            return Err(format!(
                "`{sub}` is not a request; the requests: {}",
                names()
            ));
        };
        let mut i = 0;
        while i < rest.len() {
            let w = rest[i];
            if w.starts_with("--") {
                let flag = w.split('=').next().unwrap_or(w);
                if !flags.contains(&flag) {
                    return Err(format!(
                        "`{sub}` takes {} from ROS 2, not `{flag}`",
                        if flags.is_empty() {
                            "no flags".to_string()
                        } else {
                            flags.join(", ")
                        }
                    ));
                }
                if !SWITCHES.contains(&flag) && !w.contains('=') {
                    i += 1;
                    if i >= rest.len() {
                        return Err(format!("`{flag}` needs a value"));
                    }
                }
            } else if sub != "set" {
                // `set` takes NAME=VALUE words; nothing else takes a bare word.
                return Err(format!("`{sub}` takes no bare word like `{w}`"));
            }
            i += 1;
        }
        let mut args: Vec<String> = words.iter().map(|w| w.to_string()).collect();
        args.extend(["--namespace".to_string(), namespace.to_string()]);
        Ok(Request {
            subcommand: sub.to_string(),
            args,
        })
    }
}

fn names() -> String {
    ALLOWED
        .iter()
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The reply to a request, as JSON text for `/fofpid/reply`.
pub fn reply(request: &str, ok: bool, exit_code: Option<i32>, output: &str) -> String {
    serde_json::json!({
        "request": request,
        "ok": ok,
        "exit_code": exit_code,
        "output": output.trim_end(),
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_operations_pass_with_the_namespace() {
        let r = Request::parse("switch --controller ob-fofpid --gains tuned", "ns1").unwrap();
        assert_eq!(r.subcommand, "switch");
        assert_eq!(
            r.args,
            [
                "switch",
                "--controller",
                "ob-fofpid",
                "--gains",
                "tuned",
                "--namespace",
                "ns1"
            ]
        );
        let r = Request::parse("set --joint 2 Kp=4.5 mu=0.6 --at 2", "n").unwrap();
        assert_eq!(r.args[..5], ["set", "--joint", "2", "Kp=4.5", "mu=0.6"]);
        assert!(Request::parse("stop", "n").is_ok());
        assert!(Request::parse("run --controller fofpd-i --duration=2 --json", "n").is_ok());
    }

    #[test]
    fn anything_else_is_refused_saying_what_is_allowed() {
        let e = Request::parse("inject --fault nan", "n").unwrap_err();
        assert!(
            e.contains("`inject` is not a request") && e.contains("switch"),
            "{e}"
        );
        let e = Request::parse("run --csv /etc/passwd", "n").unwrap_err();
        assert!(e.contains("not `--csv`"), "{e}");
        let e = Request::parse("switch --namespace other", "n").unwrap_err();
        assert!(e.contains("not `--namespace`"), "{e}");
        let e = Request::parse("stop now", "n").unwrap_err();
        assert!(e.contains("no bare word"), "{e}");
        let e = Request::parse("switch --controller", "n").unwrap_err();
        assert!(e.contains("needs a value"), "{e}");
        assert!(Request::parse("", "n").is_err());
        assert!(Request::parse(&"x ".repeat(40), "n").is_err());
    }

    #[test]
    fn replies_are_json() {
        let v: serde_json::Value =
            serde_json::from_str(&reply("stop", false, Some(1), "error: refused\n")).unwrap();
        assert_eq!(v["ok"], false);
        assert_eq!(v["exit_code"], 1);
        assert_eq!(v["output"], "error: refused");
    }
}
