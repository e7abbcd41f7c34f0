use bidirlab::session::RenderSettings;
use clap::{Parser, Subcommand};

mod bench;
mod commands;
mod converge;
mod embree;
mod embree_single_ray;
mod script;

#[derive(Parser)]
#[command(
    name = "bidirlab",
    version,
    about = "Explore light transport: progressive CPU path tracing and its relatives"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// Image and run options shared by every command that renders.
#[derive(clap::Args, Clone, Debug)]
pub struct ImageArgs {
    /// Image width (default: the scene's, else 256)
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (default: the scene's, else 256)
    #[arg(long)]
    pub height: Option<u32>,
    /// Longest path in segments from the camera (1 = lights seen directly)
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Seed of the sample streams
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Render threads (default: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

impl ImageArgs {
    /// `integrator`'s settings at these options' size (else the scene's), seed and threads;
    /// the max depth is left to the caller, which knows whose parameter it is.
    pub fn settings(&self, integrator: &str, scene: &bidirlab::scene::Scene) -> RenderSettings {
        let (w, h) = scene.default_resolution();
        let mut s = RenderSettings::new(
            integrator,
            self.width.unwrap_or(w),
            self.height.unwrap_or(h),
        );
        s.seed = self.seed;
        s.threads = self.threads;
        s
    }
}

/// The limits on what a scene file may ask for (`bidirlab::scene::LoadLimits`), for scenes
/// larger than its defaults; each error over a limit names its flag.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct LimitArgs {
    /// Largest buffer, scene file, or external buffer or image file, in bytes [default: 2 GiB]
    #[arg(long, value_name = "BYTES")]
    pub max_buffer_bytes: Option<u64>,
    /// Most elements in one accessor [default: 2^24]
    #[arg(long, value_name = "N")]
    pub max_accessor_count: Option<u64>,
    /// Largest width and height of one image [default: 16384]
    #[arg(long, value_name = "PIXELS")]
    pub max_image_size: Option<u32>,
    /// Most texels of all the scene's textures together [default: 2^27]
    #[arg(long, value_name = "N")]
    pub max_image_pixels: Option<u64>,
    /// Most triangles in the scene, instances included [default: 2^24]
    #[arg(long, value_name = "N")]
    pub max_triangles: Option<u64>,
    /// Most nodes in the file [default: 2^20]
    #[arg(long, value_name = "N")]
    pub max_nodes: Option<u64>,
    /// Deepest node hierarchy [default: 1024]
    #[arg(long, value_name = "LEVELS")]
    pub max_node_depth: Option<u64>,
}

impl LimitArgs {
    /// The default limits with the flags given.
    pub fn limits(&self) -> bidirlab::scene::LoadLimits {
        let d = bidirlab::scene::LoadLimits::default();
        bidirlab::scene::LoadLimits {
            max_buffer_bytes: self.max_buffer_bytes.unwrap_or(d.max_buffer_bytes),
            max_accessor_count: self.max_accessor_count.unwrap_or(d.max_accessor_count),
            max_image_size: self.max_image_size.unwrap_or(d.max_image_size),
            max_image_pixels: self.max_image_pixels.unwrap_or(d.max_image_pixels),
            max_triangles: self.max_triangles.unwrap_or(d.max_triangles),
            max_nodes: self.max_nodes.unwrap_or(d.max_nodes),
            max_node_depth: self.max_node_depth.unwrap_or(d.max_node_depth),
        }
    }

    /// Load options with these limits and `camera`.
    pub fn options(&self, camera: Option<String>) -> bidirlab::scene::LoadOptions {
        bidirlab::scene::LoadOptions {
            camera,
            limits: self.limits(),
        }
    }
}

/// Options of the commands that render one integrator.
#[derive(clap::Args, Clone, Debug)]
pub struct RenderArgs {
    /// Integrator name (see `bidirlab info --integrators`)
    #[arg(long, short = 'i', default_value = "mis")]
    pub integrator: String,
    #[command(flatten)]
    pub image: ImageArgs,
    /// The scene's camera to use, by node or camera name (default: the first)
    #[arg(long)]
    pub camera: Option<String>,
    /// Integrator parameter KEY=VALUE (repeatable)
    #[arg(long = "param", short = 'p', value_name = "KEY=VALUE")]
    pub params: Vec<String>,
    #[command(flatten)]
    pub limits: LimitArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Open the interactive viewer (the default when no command is given)
    #[cfg(feature = "viewer")]
    View(ViewArgs),
    /// Render a scene to an EXR (linear) or PNG (display) file
    Render {
        /// A built-in scene name or a .gltf/.glb file
        scene: String,
        #[command(flatten)]
        args: RenderArgs,
        /// Samples per pixel
        #[arg(long, conflicts_with = "time")]
        spp: Option<u64>,
        /// Seconds of rendering instead of an spp count
        #[arg(long)]
        time: Option<f64>,
        /// Output file: .exr or .png
        #[arg(long, short = 'o')]
        output: std::path::PathBuf,
        /// Exposure in stops for PNG output, or `auto`: the image's log-average luminance (of
        /// its lit pixels) at mid grey 0.18
        #[arg(long, default_value = "0", value_parser = parse_exposure)]
        exposure: Exposure,
        /// No progress bar
        #[arg(long)]
        quiet: bool,
    },
    /// Print RMSE, relMSE and MAPE of an image against a reference
    Compare {
        image: std::path::PathBuf,
        reference: std::path::PathBuf,
    },
    /// Print the speed table: BVH rays/s on a large scene, each integrator's samples/s
    Bench {
        /// Seconds per integrator run
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        /// Runs per figure (the median is printed)
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Height-field grid size n (2·n² triangles; 708 gives a million)
        #[arg(long, default_value_t = 708)]
        grid: u32,
        /// Sampler for the integrator runs (default: each integrator's)
        #[arg(long)]
        sampler: Option<String>,
        /// Also time Mitsuba 3 (`path` and `ptracer`) on the same scenes (needs
        /// `pip install mitsuba numpy`)
        #[arg(long)]
        mitsuba: bool,
        /// Instead of the other tables: closest-hit and shadow rays/s of our BVH against Embree's
        /// (through Mitsuba 3) on the same rays and triangles, and whether they find the same
        /// hits (needs `pip install mitsuba numpy`; scenes: cornell-box, glass-ball and the
        /// height field unless --scene names others)
        #[arg(long)]
        embree: bool,
        /// Scenes for the integrator table (built-in names or files; repeatable; default
        /// cornell-box)
        #[arg(long = "scene", value_name = "SCENE")]
        scenes: Vec<String>,
        /// Integrators for the table (repeatable; default: every registered one)
        #[arg(long = "integrator", short = 'i', value_name = "NAME")]
        integrators: Vec<String>,
        /// A SmallVCM binary you built (see bench/smallvcm/README.md): its algorithms against
        /// ours on its Cornell box, as separate processes, side by side
        #[arg(long, value_name = "PATH")]
        smallvcm: Option<std::path::PathBuf>,
        /// Render threads (default: one per core)
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Print what a scene contains, what was ignored; or list integrators and their parameters
    Info {
        /// A built-in scene name or a .gltf/.glb file
        scene: Option<String>,
        /// List the integrators and their parameters
        #[arg(long)]
        integrators: bool,
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Run integrators for equal time against a reference: error over time, plots, summary
    Converge(converge::ConvergeArgs),
    /// Regenerate docs/tradeoffs.md: every integrator on every built-in scene
    Report(converge::ReportArgs),
}

/// Options of `view`.
#[cfg(feature = "viewer")]
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ViewArgs {
    /// A built-in scene name or a .gltf/.glb file (default: the last one opened, else cornell-box)
    scene: Option<String>,
    /// Integrator to start with
    #[arg(long, short = 'i')]
    integrator: Option<String>,
    /// Framebuffer size WIDTHxHEIGHT (default: the scene's)
    #[arg(long, value_parser = parse_size)]
    size: Option<(u32, u32)>,
    /// Window size WIDTHxHEIGHT in points
    #[arg(long, value_parser = parse_size)]
    window: Option<(u32, u32)>,
    /// Show a layer group as a grid of tiles (e.g. `weighted`: bdpt's (s, t) pyramid)
    #[arg(long, value_name = "GROUP")]
    grid: Option<String>,
    /// Print a statistics line every second (also: BIDIRLAB_PRINT_STATS=1)
    #[arg(long)]
    print_stats: bool,
    /// Close the window after this many seconds
    #[arg(long)]
    exit_after: Option<f64>,
    /// Run the display benchmark and write its figures (JSON) to this file
    #[arg(long, value_name = "FILE")]
    bench: Option<std::path::PathBuf>,
    /// Start from default settings and do not save them
    #[arg(long)]
    fresh: bool,
    /// Folder for the saved settings (default: the platform's config folder)
    #[arg(long, value_name = "DIR")]
    settings_dir: Option<std::path::PathBuf>,
}

/// `render --exposure`: a number of stops, or automatic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exposure {
    Stops(f32),
    Auto,
}

fn parse_exposure(s: &str) -> Result<Exposure, String> {
    if s.trim().eq_ignore_ascii_case("auto") {
        return Ok(Exposure::Auto);
    }
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(Exposure::Stops(v)),
        _ => Err(format!("{s}: expected a number of stops or `auto`")),
    }
}

#[cfg(feature = "viewer")]
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("{s}: expected WIDTHxHEIGHT"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&v| (1..=16384).contains(&v))
    };
    match (n(w), n(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("{s}: expected WIDTHxHEIGHT, each 1..16384")),
    }
}

#[cfg(feature = "viewer")]
fn view(a: ViewArgs) -> Result<(), String> {
    let print_env = bidirlab::env_flag("BIDIRLAB_PRINT_STATS");
    bidirlab::app::run(bidirlab::app::ViewerOptions {
        scene: a.scene,
        integrator: a.integrator,
        size: a.size,
        grid: a.grid,
        print_stats: a.print_stats || print_env,
        exit_after: a.exit_after,
        bench: a.bench,
        window: a.window.map(|(w, h)| (w as f32, h as f32)),
        fresh: a.fresh,
        settings_dir: a.settings_dir,
    })
}

pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        #[cfg(feature = "viewer")]
        None => view(ViewArgs::default()),
        #[cfg(not(feature = "viewer"))]
        None => Err(format!(
            "this build has no viewer (built without the `viewer` feature); try `bidirlab render {} -o out.png` or `bidirlab --help`",
            bidirlab::scene::builtin::DEFAULT_SCENE
        )),
        #[cfg(feature = "viewer")]
        Some(Command::View(a)) => view(a),
        Some(Command::Render {
            scene,
            args,
            spp,
            time,
            output,
            exposure,
            quiet,
        }) => commands::render(&scene, &args, spp, time, &output, exposure, quiet),
        Some(Command::Compare { image, reference }) => commands::compare(&image, &reference),
        Some(Command::Bench {
            seconds,
            repeats,
            grid,
            sampler,
            mitsuba,
            embree,
            scenes,
            integrators,
            smallvcm,
            threads,
        }) => bench::bench(&bench::BenchOptions {
            seconds,
            repeats,
            grid,
            mitsuba,
            embree,
            sampler,
            scenes,
            integrators,
            smallvcm,
            threads,
        }),
        Some(Command::Info {
            scene,
            integrators,
            limits,
        }) => commands::info(scene.as_deref(), integrators, &limits),
        Some(Command::Converge(args)) => converge::converge(&args),
        Some(Command::Report(args)) => converge::report(&args),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
