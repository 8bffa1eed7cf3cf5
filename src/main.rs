//! The `hagg` binary: parse, run, map errors to one line on stderr and a non-zero exit code.

use clap::Parser;

/// glibc's malloc raises its mmap threshold each time a large block is freed; after that, big
/// transient buffers come from per-thread arenas and stay resident after they are freed. Fixing
/// the threshold at 2 MiB returns every block of 2 MiB or more to the system when it is freed:
/// `hagg segment` on 1M points peaked at 692 MB instead of 766–788 MB, at the same speed within
/// this machine's noise (3.9–4.1 s against 3.7–3.9 s).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn tune_allocator() {
    extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
    }
    const M_MMAP_THRESHOLD: i32 = -3;
    // SAFETY: called once at start-up, before any other thread exists; mallopt only changes a
    // tunable of glibc's allocator.
    unsafe {
        mallopt(M_MMAP_THRESHOLD, 2 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn tune_allocator() {}

fn main() {
    tune_allocator();
    let cli = hagg::cli::args::Cli::parse();
    if let Err(e) = hagg::cli::run(cli) {
        // A closed pipe (`hagg info x | head`) is not a failure.
        if e.chain().any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        }) {
            return;
        }
        eprintln!("hagg: error: {e:#}");
        std::process::exit(1);
    }
}
