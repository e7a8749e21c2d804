//! Result reports: the paper's tables side by side with dexplan's own measurements.

pub mod baseline;
pub mod calibration;
pub mod campaign;
pub mod cross;
pub mod paper;
pub mod plots;
pub mod summary;
pub mod table1;
pub mod table3;

/// What machine and when, for report headers: CPU model, cores, UTC date.
pub fn machine_line() -> String {
    let mut system = sysinfo::System::new();
    system.refresh_cpu_list(sysinfo::CpuRefreshKind::nothing());
    let cpu = system
        .cpus()
        .first()
        .map(|c| c.brand().trim())
        .filter(|b| !b.is_empty())
        .unwrap_or("unknown CPU")
        .to_string();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores, {}", utc_date())
}

/// Today's date (UTC) as YYYY-MM-DD.
pub fn utc_date() -> String {
    jiff::Timestamp::now().strftime("%Y-%m-%d").to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn date_format() {
        let d = super::utc_date();
        assert_eq!(d.len(), 10);
        assert!(d.starts_with("20"));
    }
}
