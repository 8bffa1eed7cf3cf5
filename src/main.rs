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

/// The system allocator, with every block of [`HUGE_FROM`](huge::HUGE_FROM) bytes or more marked
/// for transparent huge pages (`madvise(MADV_HUGEPAGE)`, as glibc's `glibc.malloc.hugetlb=1`
/// tunable does for its own mappings, without needing the environment set before start-up). Such
/// blocks are fresh mappings (the mmap threshold above), and the hierarchy allocates and frees
/// many: on 1M points `segment` took 464k page faults, 270k with the advice, and ran 7.80 → 7.41 s,
/// `features` 3.47 → 3.14 s (medians of 5 alternated runs, the same peak memory; the tunable,
/// which also advises glibc's heaps, 120k faults). That advice split the mappings (see
/// `advise`); advising the whole mapping, a later run went 282k → 153k faults. Where the kernel's setting is `never` the
/// advice does nothing.
#[cfg(target_os = "linux")]
mod huge {
    use std::alloc::{GlobalAlloc, Layout, System};

    /// Blocks from this size on are advised.
    pub const HUGE_FROM: usize = 2 << 20;

    pub struct HugePages;

    extern "C" {
        fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
    }
    const MADV_HUGEPAGE: i32 = 14;
    const PAGE: usize = 4096;

    /// Advises every page that `[p, p + size)` touches; a failure only loses the advice.
    ///
    /// The whole mapping, not only the pages inside the block: glibc's block starts 16 bytes into
    /// its mapping, and advising from the next page on split the mapping in two areas with
    /// different flags, so glibc's `mremap` for a growing block failed (`EFAULT`: the range
    /// spans two areas) and it copied the block instead. On 1M points that copying was 42% of
    /// `segment`'s page faults.
    fn advise(p: *mut u8, size: usize) {
        if p.is_null() || size < HUGE_FROM {
            return;
        }
        let start = p as usize / PAGE * PAGE;
        let end = (p as usize + size).next_multiple_of(PAGE);
        if end > start {
            // SAFETY: the range covers the pages of a live allocation of `size` bytes at `p` (for a
            // block this large, its own mapping); the advice changes how the kernel backs those
            // pages, never their contents.
            unsafe {
                madvise(start as *mut std::ffi::c_void, end - start, MADV_HUGEPAGE);
            }
        }
    }

    // SAFETY: every call is forwarded to `System` unchanged; `advise` only adds a hint.
    unsafe impl GlobalAlloc for HugePages {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            // SAFETY: the caller's contract is `System`'s.
            let p = unsafe { System.alloc(layout) };
            advise(p, layout.size());
            p
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            // SAFETY: as above.
            let p = unsafe { System.alloc_zeroed(layout) };
            advise(p, layout.size());
            p
        }
        unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
            // SAFETY: as above.
            unsafe { System.dealloc(p, layout) }
        }
        unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            // SAFETY: as above.
            let q = unsafe { System.realloc(p, layout, new_size) };
            advise(q, new_size);
            q
        }
    }
}

#[cfg(target_os = "linux")]
#[global_allocator]
static ALLOCATOR: huge::HugePages = huge::HugePages;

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
