//! Child processes that never outlive the `mca` process that started them.

use std::os::unix::process::CommandExt;
use std::process::Command;

/// Makes the kernel send the child SIGTERM when this process ends, however it ends (SIGKILL,
/// a crash): a part, or a benchmark peer, then stops the way it stops on Ctrl-C instead of
/// running on with nobody to supervise or stop it. The signal comes when the *thread* that
/// spawned the child ends, so call this only from a thread that lives as long as the
/// process (the launcher's and the benchmarks' main threads).
pub(crate) fn stop_with_parent(cmd: &mut Command) -> &mut Command {
    let parent = std::process::id();
    // SAFETY: the closure runs between fork and exec, so it only makes system calls
    // (prctl, getppid) and builds errors from raw codes, without allocating.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have died before the prctl above: then no signal would come.
            if libc::getppid() as u32 != parent {
                return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        })
    }
}
