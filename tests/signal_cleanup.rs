//! `terraingen::export::remove_pending_temporaries`, as a SIGINT/SIGTERM handler calls it: it
//! deletes every live temporary file of the process, also while other threads are writing,
//! and no new one appears afterwards. Its own test binary, because the call stops all later
//! writes of the process.

use std::path::Path;

use terraingen::export::{remove_pending_temporaries, write_atomic, Staging};

fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

#[test]
fn pending_temporaries_are_removed_while_writers_run_and_none_appear_after() {
    let dir = tempfile::tempdir().unwrap();
    // a staged, uncommitted file: its temporary is on disk
    let mut staging = Staging::default();
    staging
        .stage(dir.path().join("big.obj"), |w| w.write_all(&[b'v'; 4096]))
        .unwrap();
    assert_eq!(hidden(dir.path()).len(), 1);
    // writers racing the handler: each writes files until writing is refused
    let writers: Vec<_> = (0..4)
        .map(|k| {
            let dir = dir.path().to_path_buf();
            std::thread::spawn(move || {
                let mut n = 0usize;
                loop {
                    let path = dir.join(format!("w{k}_{}.obj", n % 3));
                    match write_atomic(&path, |w| w.write_all(&[b'x'; 65536])) {
                        Ok(()) => n += 1,
                        Err(e) => return (n, e.report()),
                    }
                }
            })
        })
        .collect();
    std::thread::sleep(std::time::Duration::from_millis(200));
    let removed = remove_pending_temporaries();
    assert!(removed >= 1, "the staged temporary at least");
    for w in writers {
        let (_, e) = w.join().unwrap();
        assert!(e.contains("stopping") || e.contains("No such file"), "{e}");
    }
    assert_eq!(hidden(dir.path()), Vec::<String>::new());
    // the staged file can no longer be committed, and its target was never created
    assert!(staging.commit().is_err());
    assert!(!dir.path().join("big.obj").exists());
    let e = write_atomic(dir.path().join("late.obj"), |w| w.write_all(b"x")).unwrap_err();
    assert!(
        e.report().contains("late.obj") && e.report().contains("stopping"),
        "{}",
        e.report()
    );
    assert_eq!(hidden(dir.path()), Vec::<String>::new());
}
