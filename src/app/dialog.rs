//! Native file dialogs for Open and the export folder, through rfd's XDG desktop portal
//! backend (a D-Bus call to `org.freedesktop.portal.FileChooser`, which the desktop answers
//! with its own dialog, GNOME's, KDE's or another; libdbus is loaded at run time, so nothing
//! is needed to build), falling back to `zenity` where there is no portal, as rfd does.
//!
//! A dialog waits for a person, so it runs on a thread of its own and the window goes on
//! rendering and repainting meanwhile; the answer arrives through [`Dialogs::poll`]. rfd
//! says only "a path" or "none", so whether there was a dialog at all is read from what rfd
//! logs on that thread ("Failed to connect to session bus", "Using zenity fallback", …):
//! with neither a portal nor zenity (a bare Xvfb, a container), the answer is
//! [`Outcome::Unavailable`] with rfd's reason, and the typed path field and drag-and-drop stay
//! the way in.

use std::cell::RefCell;
use std::path::PathBuf;
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// What a dialog is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// A scene file (.gltf/.glb) to open.
    OpenScene,
    /// The folder exports go to.
    ExportFolder,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub purpose: Purpose,
    /// Where the dialog starts.
    pub folder: Option<PathBuf>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Picked(PathBuf),
    Cancelled,
    /// No dialog could be shown; the reason, as rfd gave it.
    Unavailable(String),
}

/// Shows a dialog and waits for its answer (on the dialog thread).
pub type Picker = Arc<dyn Fn(&Request) -> Outcome + Send + Sync>;

/// A dialog still open after this long may be hung (a portal that never answers): asking
/// again abandons it and opens another.
const PATIENCE: Duration = Duration::from_secs(30);

pub struct Dialogs {
    picker: Picker,
    pending: Option<(Purpose, Instant, mpsc::Receiver<Outcome>)>,
}

impl Default for Dialogs {
    fn default() -> Self {
        Dialogs {
            picker: Arc::new(native),
            pending: None,
        }
    }
}

impl Dialogs {
    /// Replaces the native dialogs (tests: a picker that answers without a person).
    pub fn set_picker(&mut self, picker: Picker) {
        self.picker = picker;
    }

    /// The purpose of the dialog now open, if any.
    pub fn open(&self) -> Option<Purpose> {
        self.pending.as_ref().map(|(p, _, _)| *p)
    }

    /// Opens a dialog on its own thread; `wake` is called when it is answered. `Err` says why
    /// none was opened (one is open already, or no thread could start).
    pub fn ask(
        &mut self,
        request: Request,
        wake: impl Fn() + Send + 'static,
    ) -> Result<(), String> {
        if let Some((_, since, _)) = &self.pending {
            if since.elapsed() < PATIENCE {
                return Err("a file dialog is open already (it may be behind this window)".into());
            }
        }
        let (tx, rx) = mpsc::channel();
        let picker = self.picker.clone();
        let purpose = request.purpose;
        std::thread::Builder::new()
            .name("bidirlab-dialog".into())
            .spawn(move || {
                let _ = tx.send(picker(&request));
                wake();
            })
            .map_err(|e| format!("cannot open a file dialog: {e}"))?;
        self.pending = Some((purpose, Instant::now(), rx));
        Ok(())
    }

    /// The answer of the open dialog, once there is one.
    pub fn poll(&mut self) -> Option<(Purpose, Outcome)> {
        let (purpose, _, rx) = self.pending.as_ref()?;
        let outcome = match rx.try_recv() {
            Ok(o) => o,
            Err(mpsc::TryRecvError::Empty) => return None,
            Err(mpsc::TryRecvError::Disconnected) => {
                Outcome::Unavailable("the file dialog stopped".into())
            }
        };
        let purpose = *purpose;
        self.pending = None;
        Some((purpose, outcome))
    }
}

thread_local! {
    /// What rfd logged on this thread while a dialog was asked for.
    static LOGGED: RefCell<Option<Vec<String>>> = const { RefCell::new(None) };
}

/// Keeps rfd's warnings and errors on the thread that asked for a dialog; drops everything
/// else, as having no logger did.
struct RfdLog;

impl log::Log for RfdLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn && m.target().starts_with("rfd")
    }

    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            LOGGED.with(|l| {
                if let Some(v) = l.borrow_mut().as_mut() {
                    v.push(r.args().to_string());
                }
            });
        }
    }

    fn flush(&self) {}
}

static RFD_LOG: RfdLog = RfdLog;

/// True if rfd's messages can be read (no other logger was installed first).
fn listen_to_rfd() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| {
        let ok = log::set_logger(&RFD_LOG).is_ok();
        if ok {
            log::set_max_level(log::LevelFilter::Warn);
        }
        ok
    })
}

/// How rfd's answer and its messages read: `None` with a failed fallback (or, when the
/// messages cannot be read, nothing to tell by) is no dialog at all.
pub fn classify(picked: Option<PathBuf>, logged: &[String]) -> Outcome {
    if let Some(p) = picked {
        return Outcome::Picked(p);
    }
    let fell_back = logged.iter().any(|l| l.contains("zenity fallback"));
    let fallback_failed = logged.iter().any(|l| l.contains("with zenity"));
    if fell_back && fallback_failed {
        let reasons: Vec<&str> = logged
            .iter()
            .filter(|l| !l.contains("zenity fallback"))
            .map(|l| l.as_str())
            .collect();
        return Outcome::Unavailable(reasons.join("; "));
    }
    Outcome::Cancelled
}

/// The desktop's dialog through rfd (blocks this thread until it is answered).
pub fn native(request: &Request) -> Outcome {
    let listening = listen_to_rfd();
    LOGGED.with(|l| *l.borrow_mut() = Some(Vec::new()));
    let mut d = rfd::FileDialog::new();
    if let Some(f) = request.folder.as_ref().filter(|f| f.is_dir()) {
        d = d.set_directory(f);
    }
    let picked = match request.purpose {
        Purpose::OpenScene => d
            .set_title("Open a scene")
            .add_filter("glTF scene", &["gltf", "glb"])
            .add_filter("all files", &["*"])
            .pick_file(),
        Purpose::ExportFolder => d.set_title("Folder for exports").pick_folder(),
    };
    let logged = LOGGED.with(|l| l.borrow_mut().take()).unwrap_or_default();
    if !listening && picked.is_none() {
        // Another logger took rfd's messages: a missing dialog reads as a cancelled one.
        return Outcome::Cancelled;
    }
    classify(picked, &logged)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_portal_and_no_zenity_is_no_dialog_and_says_why() {
        let logged = [
            "Failed to connect to session bus: Some(\"org.freedesktop.DBus.Error.NotSupported\")"
                .to_string(),
            "Using zenity fallback".to_string(),
            "Failed to pick file with zenity: No such file or directory (os error 2)".to_string(),
        ];
        match classify(None, &logged) {
            Outcome::Unavailable(why) => {
                assert!(
                    why.contains("session bus") && why.contains("zenity"),
                    "{why}"
                )
            }
            o => panic!("{o:?}"),
        }
        // The portal's dialog, closed without a choice.
        assert_eq!(classify(None, &[]), Outcome::Cancelled);
        // zenity's dialog, closed without a choice.
        assert_eq!(
            classify(None, &["Using zenity fallback".to_string()]),
            Outcome::Cancelled
        );
        assert_eq!(
            classify(Some("/a/b.glb".into()), &logged),
            Outcome::Picked("/a/b.glb".into())
        );
    }

    /// The real rfd where no dialog can exist: no display, no session bus, no zenity (CI's
    /// test run). Elsewhere a real dialog could open and wait for a person: skipped.
    #[test]
    fn without_a_portal_the_real_dialog_says_why() {
        let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
        let zenity = std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("zenity").is_file()));
        if set("DISPLAY") || set("WAYLAND_DISPLAY") || set("DBUS_SESSION_BUS_ADDRESS") || zenity {
            eprintln!("NOTICE: skipped: a display, a session bus or zenity is here, so a real dialog could open");
            return;
        }
        let r = Request {
            purpose: Purpose::ExportFolder,
            folder: None,
        };
        match native(&r) {
            Outcome::Unavailable(why) => assert!(!why.is_empty()),
            o => panic!("{o:?}"),
        }
    }
}
