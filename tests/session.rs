//! The progressive session the viewer drives: it accumulates in the background, reports
//! statistics, hands out snapshots at any time, pauses, and stops or restarts within one band's
//! work (checked by interrupting a pass that would take far longer than a band).

mod common;
use bidirlab::session::{RenderSession, RenderSettings};
use common::*;
use std::time::{Duration, Instant};

fn wait_for(mut cond: impl FnMut() -> bool, what: &str) {
    let t = Instant::now();
    while !cond() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn accumulates_pauses_and_reports() {
    let scene = builtin("cornell-box");
    let session = RenderSession::new(scene, RenderSettings::new("mis", 32, 32)).unwrap();
    wait_for(|| session.stats().spp >= 3, "three passes");
    assert_eq!(session.layer_names()[0], "image");
    assert_eq!(session.layer_names().len(), 5);
    let img = session.snapshot(0);
    assert!(img.mean().x > 0.0);
    session.pause();
    std::thread::sleep(Duration::from_millis(50));
    let a = session.stats();
    std::thread::sleep(Duration::from_millis(100));
    let b = session.stats();
    assert!(
        b.paused && a.spp == b.spp && a.elapsed == b.elapsed,
        "a paused session renders nothing"
    );
    session.resume();
    wait_for(|| session.stats().spp > b.spp, "rendering to resume");
    let s = session.stats();
    assert!(s.samples >= s.spp * 32 * 32 && s.closest_rays >= s.samples && s.shadow_rays > 0);
    assert!(s.samples_per_second() > 0.0 && s.rays_per_second() > s.samples_per_second());
    assert_eq!(s.dropped, 0);
}

#[test]
fn stop_and_restart_interrupt_a_long_pass() {
    let scene = builtin("cornell-box");
    // One pass of this is ~1000 bands of deep paths: seconds of work on two cores.
    let slow = RenderSettings::new("mis", 1024, 1024).with_param("rr_depth", "1000");
    let mut session = RenderSession::new(scene, slow.clone()).unwrap();
    wait_for(|| session.film().lock_band(0).passes >= 1, "the first band");
    session.stop();
    let film = session.film().clone();
    let done = (0..film.band_count())
        .filter(|&b| film.lock_band(b).passes > 0)
        .count();
    assert!(
        done < film.band_count() / 2,
        "stop waited for the pass: {done} of {} bands",
        film.band_count()
    );
    let after: Vec<u64> = (0..film.band_count())
        .map(|b| film.lock_band(b).passes)
        .collect();
    std::thread::sleep(Duration::from_millis(50));
    let later: Vec<u64> = (0..film.band_count())
        .map(|b| film.lock_band(b).passes)
        .collect();
    assert_eq!(after, later, "nothing renders after stop");

    // Restart with other settings: a new film with the new integrator's layers.
    let mut s = RenderSettings::new("nee", 64, 48);
    s.spp_limit = Some(2);
    session.restart(s).unwrap();
    session.wait().unwrap();
    let st = session.stats();
    assert!(st.finished && st.spp == 2 && st.integrator == "nee");
    assert_eq!(session.layer_names(), vec!["image".to_string()]);
    assert_eq!(session.snapshot(0).width, 64);

    // Invalid settings are refused and the current render is kept.
    let e = session
        .restart(RenderSettings::new("nope", 8, 8))
        .unwrap_err();
    assert!(e.contains("valid integrators"), "{e}");
    assert_eq!(session.settings().integrator, "nee");
}

/// Thread count changes speed, never the image: the sample streams depend only on
/// (seed, pixel, pass, dimension).
#[test]
fn images_do_not_depend_on_the_thread_count() {
    let scene = builtin("cornell-box");
    let run = |threads: usize| {
        let mut s = settings("mis", 48, 40, 4, &[]);
        s.threads = threads;
        render(&scene, s).0.snapshot(0)
    };
    assert_eq!(run(1).pixels, run(2).pixels);
    let mut other_seed = settings("mis", 48, 40, 4, &[]);
    other_seed.seed = 7;
    assert_ne!(
        render(&scene, other_seed).0.snapshot(0).pixels,
        run(2).pixels
    );
}
