//! Long runs: a session driven from several threads at once (restarts with other integrators
//! and parameters, scene switches, pauses, resumes, snapshots, statistics, bounded waits) must
//! never deadlock, panic, let a NaN into a snapshot, or grow without bound.
//!
//! `soak_short` runs in the ordinary suite (about ten seconds); `cargo test --release --
//! --ignored soak` runs `soak_long` (five minutes, or `BIDIRLAB_SOAK_SECONDS`). A watchdog
//! fails the test when any driver makes no progress for `STALL`, so a deadlock is a failure
//! with a message rather than CI's time limit.

mod common;
use bidirlab::sampler::Pcg32;
use bidirlab::scene::builtin;
use bidirlab::session::{RenderSession, RenderSettings, WaitError};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

/// A driver that completes no operation for this long is stuck.
const STALL: Duration = Duration::from_secs(60);

/// Resident memory growth allowed from the end of the warm-up to the end of the run. Every
/// film is at most 96 × 64 pixels with 16 layers (under 2 MiB) and at most two are alive at a
/// time, so steady state is reached within the warm-up; this bound leaves room for the
/// allocator's arenas and the photon maps of the largest settings, not for a leak per restart
/// (thousands of restarts would leak far more).
const RSS_GROWTH_BOUND_MIB: f64 = 48.0;

/// Settings a person might pick in the viewer: every integrator, a few parameters (some
/// invalid, which must be refused with the current render kept), limits or none.
fn random_settings(rng: &mut Pcg32) -> RenderSettings {
    let names = bidirlab::integrators::names();
    let name = names[(rng.next_u32() as usize) % names.len()];
    let (w, h) = (16 + rng.next_u32() % 80, 16 + rng.next_u32() % 48);
    let mut s = RenderSettings::new(name, w, h);
    s.threads = 1 + (rng.next_u32() % 2) as usize;
    match rng.next_u32() % 4 {
        0 => s.spp_limit = Some(1 + (rng.next_u32() % 4) as u64),
        1 => s.time_limit = Some(0.05 * rng.next_f32() as f64),
        _ => {}
    }
    let params: &[(&str, &str)] = match name {
        "vpl" => &[("vpls", "1"), ("vpls", "512"), ("clamp", "0")],
        "photon" => &[("photons", "1"), ("photons", "20000"), ("radius", "1e-6")],
        "vcm" => &[("mode", "bpm"), ("mode", "ppm"), ("radius", "1e3")],
        _ => &[("max_depth", "1"), ("max_depth", "64"), ("max_depth", "-3")],
    };
    if rng.next_u32().is_multiple_of(2) {
        let (k, v) = params[(rng.next_u32() as usize) % params.len()];
        s = s.with_param(k, v);
    }
    s
}

fn soak(duration: Duration) {
    let scenes: Vec<Arc<bidirlab::scene::Scene>> = ["cornell-box", "door", "lamp-caustic"]
        .iter()
        .map(|n| Arc::new(builtin::open(n).expect("built-in scene")))
        .collect();
    let session = Arc::new(RwLock::new(
        RenderSession::new(scenes[0].clone(), RenderSettings::new("mis", 48, 32)).unwrap(),
    ));
    let done = Arc::new(AtomicBool::new(false));
    let progress: Arc<[AtomicU64; 3]> = Arc::new(Default::default());
    let last_op: Arc<Mutex<[&'static str; 3]>> = Arc::new(Mutex::new([""; 3]));
    let bad_pixels = Arc::new(AtomicU64::new(0));
    let note = |i: usize, op: &'static str, progress: &[AtomicU64; 3], last: &Mutex<_>| {
        let mut l: std::sync::MutexGuard<[&'static str; 3]> = last.lock().unwrap();
        l[i] = op;
        progress[i].fetch_add(1, Ordering::SeqCst);
    };

    let mut drivers = Vec::new();
    // 0: restarts, scene switches, stops and bounded waits (the writer).
    {
        let (session, done, progress, last_op, scenes) = (
            session.clone(),
            done.clone(),
            progress.clone(),
            last_op.clone(),
            scenes.clone(),
        );
        drivers.push(std::thread::spawn(move || {
            let mut rng = Pcg32::new(11, 1);
            while !done.load(Ordering::SeqCst) {
                let settings = random_settings(&mut rng);
                let mut s = session.write().unwrap();
                match rng.next_u32() % 6 {
                    0 => {
                        let scene = scenes[(rng.next_u32() as usize) % scenes.len()].clone();
                        let _ = s.set_scene(scene, settings);
                        note(0, "set_scene", &progress, &last_op);
                    }
                    1 => {
                        s.stop();
                        note(0, "stop", &progress, &last_op);
                        let _ = s.restart(settings);
                    }
                    2 => {
                        let r = s.wait_timeout(Duration::from_millis(20));
                        let limited =
                            s.settings().spp_limit.is_some() || s.settings().time_limit.is_some();
                        if !limited {
                            assert!(
                                matches!(r, Err(WaitError::NoLimit) | Ok(())),
                                "a session with no limit must not be waited on: {r:?}"
                            );
                        }
                        note(0, "wait_timeout", &progress, &last_op);
                    }
                    _ => {
                        let _ = s.restart(settings);
                        note(0, "restart", &progress, &last_op);
                    }
                }
                drop(s);
                std::thread::sleep(Duration::from_millis((rng.next_u32() % 20) as u64));
            }
        }));
    }
    // 1: pauses and resumes; 2: snapshots of every layer and statistics (the readers).
    for i in 1..3 {
        let (session, done, progress, last_op, bad_pixels) = (
            session.clone(),
            done.clone(),
            progress.clone(),
            last_op.clone(),
            bad_pixels.clone(),
        );
        drivers.push(std::thread::spawn(move || {
            let mut rng = Pcg32::new(12 + i as u64, 1);
            while !done.load(Ordering::SeqCst) {
                let s = session.read().unwrap();
                if i == 1 {
                    match rng.next_u32() % 3 {
                        0 => s.pause(),
                        1 => {
                            s.pause_and_wait();
                        }
                        _ => s.resume(),
                    }
                    note(1, "pause/resume", &progress, &last_op);
                } else {
                    let layers = s.layer_names().len();
                    let image = s.snapshot((rng.next_u32() as usize) % layers);
                    let bad = image.pixels.iter().filter(|c| !c.is_finite()).count();
                    bad_pixels.fetch_add(bad as u64, Ordering::SeqCst);
                    let st = s.stats();
                    assert!(st.elapsed.is_finite() && st.elapsed >= 0.0);
                    note(2, "snapshot", &progress, &last_op);
                }
                drop(s);
                std::thread::sleep(Duration::from_millis((rng.next_u32() % 5) as u64));
            }
        }));
    }

    // The watchdog, and the memory readings.
    let start = Instant::now();
    let warm_up = duration / 4;
    let mut warm_rss = None;
    let mut seen = [0u64; 3];
    let mut moved = [Instant::now(); 3];
    while start.elapsed() < duration {
        std::thread::sleep(Duration::from_millis(100));
        for i in 0..3 {
            let n = progress[i].load(Ordering::SeqCst);
            if n != seen[i] {
                (seen[i], moved[i]) = (n, Instant::now());
            }
            if moved[i].elapsed() > STALL {
                panic!(
                    "driver {i} made no progress for {} s (deadlock?): last operations {:?}, progress {seen:?}",
                    STALL.as_secs(),
                    last_op.lock().unwrap()
                );
            }
        }
        if drivers.iter().any(|d| d.is_finished()) {
            break; // a driver panicked: joined below
        }
        if warm_rss.is_none() && start.elapsed() >= warm_up {
            warm_rss = common::resident_mib();
        }
    }
    done.store(true, Ordering::SeqCst);
    for d in drivers {
        d.join().expect("a driver panicked");
    }
    // Resume whatever the pauser left paused, then stop: both bounded.
    let mut s = session.write().unwrap();
    s.resume();
    s.stop();
    let end_rss = common::resident_mib();
    let ops: u64 = seen.iter().sum();
    eprintln!(
        "soak {:.0} s: {ops} operations ({} writer, {} pauser, {} reader); resident {:?} MiB after warm-up, {:?} MiB at the end",
        start.elapsed().as_secs_f64(),
        seen[0],
        seen[1],
        seen[2],
        warm_rss.map(|r| r.round()),
        end_rss.map(|r| r.round())
    );
    assert!(seen.iter().all(|&n| n > 10), "too few operations: {seen:?}");
    assert_eq!(
        bad_pixels.load(Ordering::SeqCst),
        0,
        "non-finite snapshot pixels"
    );
    if let (Some(a), Some(b)) = (warm_rss, end_rss) {
        assert!(
            b - a <= RSS_GROWTH_BOUND_MIB,
            "resident memory grew {:.1} MiB after the warm-up ({a:.1} -> {b:.1})",
            b - a
        );
    }
}

#[test]
fn soak_short() {
    soak(Duration::from_secs(10));
}

#[test]
#[ignore = "minutes long: cargo test --release -- --ignored soak"]
fn soak_long() {
    soak(common::soak_duration());
}

/// A session with no limit, or a paused one, is an error to wait on, not a hang; a timeout
/// returns with the render still going; a stop always returns.
#[test]
fn every_blocking_call_returns() {
    let scene = Arc::new(builtin::open("cornell-box").unwrap());
    let mut endless =
        RenderSession::new(scene.clone(), RenderSettings::new("mis", 16, 16)).unwrap();
    assert_eq!(endless.wait(), Err(WaitError::NoLimit));
    assert!(endless.is_running());
    let mut limited = RenderSettings::new("mis", 16, 16);
    limited.spp_limit = Some(1_000_000_000);
    endless.restart(limited.clone()).unwrap();
    let t = Instant::now();
    assert_eq!(
        endless.wait_timeout(Duration::from_millis(200)),
        Err(WaitError::TimedOut)
    );
    assert!(t.elapsed() < Duration::from_secs(5) && endless.is_running());
    assert!(endless.pause_and_wait());
    assert_eq!(endless.wait(), Err(WaitError::Paused));
    endless.resume();
    endless.stop();
    assert!(!endless.is_running());
    assert_eq!(
        endless.wait(),
        Ok(()),
        "a stopped session has nothing to wait for"
    );
    limited.spp_limit = Some(2);
    endless.restart(limited).unwrap();
    assert_eq!(endless.wait(), Ok(()));
    assert!(endless.is_finished());
}
