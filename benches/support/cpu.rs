//! The process's CPU time, for benches that report it beside wall time (on a loaded machine
//! it leaves out the time the threads waited for a core).

/// User + system CPU seconds of this process so far (Linux `/proc/self/stat`, in clock ticks
/// of 1/100 s); `None` where that file cannot be read or parsed.
pub fn process_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // the fields after the command name (which is in parentheses and may hold spaces)
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i)?.parse::<f64>().ok();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name
    Some((ticks(11)? + ticks(12)?) / 100.0)
}
