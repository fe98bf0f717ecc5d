//! The floor under any converter of a raw PDD: open, fstat, read and close every file once,
//! on JOBS threads, with nothing parsed or written. `pdd convert` opens every annotation and
//! every image (for its size and header check); the Python reference opens the annotations
//! only. std only, so benches/convert_bench.sh compiles it with plain `rustc -O`.
//!
//! usage: read_floor RAW_DIR SUBFOLDERS JOBS   (SUBFOLDERS e.g. anno,rgb); prints
//! "SECONDS FILES" for the reading alone (the listing is not timed).

use std::io::Read;
use std::path::PathBuf;

fn sorted(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    v.sort();
    v
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, root, subs, jobs] = args.as_slice() else {
        eprintln!("usage: read_floor RAW_DIR SUBFOLDERS JOBS");
        std::process::exit(2);
    };
    let jobs: usize = jobs.parse().expect("JOBS is a number");
    let mut files = Vec::new();
    for driver in sorted(&PathBuf::from(root).join("routes")) {
        for route in sorted(&driver) {
            for sub in subs.split(',') {
                files.extend(sorted(&route.join(sub)));
            }
        }
    }
    let start = std::time::Instant::now();
    let read: usize = std::thread::scope(|s| {
        let handles: Vec<_> = (0..jobs)
            .map(|j| {
                let files = &files;
                s.spawn(move || {
                    let mut buf = Vec::new();
                    let mut n = 0;
                    for path in files.iter().skip(j).step_by(jobs) {
                        let file = std::fs::File::open(path).expect("file opens");
                        let len = file.metadata().expect("fstat").len();
                        buf.clear();
                        (&file).take(len).read_to_end(&mut buf).expect("file reads");
                        n += 1;
                    }
                    n
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("reader thread")).sum()
    });
    println!("{:.4} {read}", start.elapsed().as_secs_f64());
}
