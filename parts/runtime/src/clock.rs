//! Time and scheduling: CLOCK_MONOTONIC in nanoseconds, sleeping to absolute deadlines with a
//! final spin, timer slack, SCHED_FIFO and CPU pinning.
//!
//! Sleeping to an absolute deadline lands ~90 us late with the default 50 us timer slack on
//! these machines; with the slack at 1 ns and a short spin before the deadline a 1 kHz loop
//! starts within a few microseconds of its deadline.

/// CLOCK_MONOTONIC now, in nanoseconds. One clock for every process of the host.
#[inline]
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The first deadline of a periodic loop started at `now_ns`: the earliest `k * period_ns +
/// phase_ns` at least `lead_ns` ahead (so the first cycle sleeps and spins like every other).
/// Deadlines on one grid put a thread at the same place in each period wherever it started,
/// so threads of equal period in different parts keep their order, and the place can be kept
/// off the kernel's tick ([`mca_config::default_phase`]).
pub fn first_deadline(now_ns: u64, period_ns: u64, phase_ns: u64, lead_ns: u64) -> u64 {
    let period = period_ns.max(1);
    let phase = phase_ns % period;
    let earliest = now_ns.saturating_add(lead_ns);
    // How far `earliest` is past the grid point at or below it.
    let past = (earliest % period + period - phase) % period;
    if past == 0 {
        earliest
    } else {
        earliest + (period - past)
    }
}

/// Sleeps until `deadline_ns - spin_ns` on the monotonic clock, then spins until `deadline_ns`.
/// Returns the time at which it returned.
#[inline]
pub fn sleep_until(deadline_ns: u64, spin_ns: u64) -> u64 {
    let wake = deadline_ns.saturating_sub(spin_ns);
    if mono_ns() < wake {
        let ts = libc::timespec {
            tv_sec: (wake / 1_000_000_000) as libc::time_t,
            tv_nsec: (wake % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: plain syscall with a valid timespec; an EINTR wake-up is fine: we spin after.
        unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            );
        }
    }
    loop {
        let now = mono_ns();
        if now >= deadline_ns {
            return now;
        }
        std::hint::spin_loop();
    }
}

/// Sets the calling thread's timer slack to 1 ns so absolute sleeps wake on time.
pub fn set_low_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes an integer argument and affects only the calling thread.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
}

/// Puts the calling thread under SCHED_FIFO at `priority`. Fails without CAP_SYS_NICE.
pub fn set_fifo_priority(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid sched_param.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// Pins the calling thread to one CPU.
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    set_allowed_cpus(&[cpu])
}

/// Lets the calling thread run on `cpus` only.
pub fn set_allowed_cpus(cpus: &[usize]) -> Result<(), String> {
    // SAFETY: cpu_set_t is plain data.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(format!("cpu {cpu} out of range"));
        }
        // SAFETY: within the set for cpu < CPU_SETSIZE (checked above).
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    // SAFETY: the calling thread (0) and a set of the size passed.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// The CPUs the calling thread may run on, in ascending order.
pub fn allowed_cpus() -> Result<Vec<usize>, String> {
    // SAFETY: cpu_set_t is plain data, filled by the kernel.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: the calling thread (0) and a set of the size passed.
    let rc =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error().to_string());
    }
    // SAFETY: CPU_ISSET reads within the set for cpu < CPU_SETSIZE.
    Ok((0..libc::CPU_SETSIZE as usize)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::first_deadline;
    use proptest::prelude::*;

    #[test]
    fn the_first_deadline_is_the_next_grid_point_after_the_lead() {
        // 1 ms grid at +0.5 ms, started at 10.2 ms with 250 us lead: 10.5 ms.
        assert_eq!(
            first_deadline(10_200_000, 1_000_000, 500_000, 250_000),
            10_500_000
        );
        // 10.3 ms + 250 us lands past 10.5 ms: the next point, 11.5 ms.
        assert_eq!(
            first_deadline(10_300_000, 1_000_000, 500_000, 250_000),
            11_500_000
        );
        // Exactly on a grid point after the lead: that point.
        assert_eq!(
            first_deadline(10_250_000, 1_000_000, 500_000, 250_000),
            10_500_000
        );
        // A phase of a whole period or more wraps around.
        assert_eq!(first_deadline(0, 1_000, 2_300, 0), 300);
    }

    proptest! {
        #[test]
        fn the_first_deadline_is_on_the_grid_and_the_earliest_after_the_lead(
            now in 0u64..1 << 50,
            period in 1u64..1 << 30,
            phase in 0u64..1 << 31,
            lead in 0u64..1 << 30,
        ) {
            let d = first_deadline(now, period, phase, lead);
            prop_assert_eq!(d % period, phase % period);
            prop_assert!(d >= now + lead);
            prop_assert!(d < now + lead + period);
        }
    }
}
