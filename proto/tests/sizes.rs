//! Every kind at its largest fits the paper's 576-byte packet, and the size table in the
//! crate docs is the measured one.

use palanquin_proto::sizes::{datagram_len, largest, largest_candidates, size_table_rows};
use palanquin_proto::{Kind, MAX_DATAGRAM};

macro_rules! fits {
    ($($name:ident => $kind:ident),+ $(,)?) => {$(
        #[test]
        fn $name() {
            for m in largest_candidates(Kind::$kind) {
                let n = datagram_len(&m);
                assert!(n <= MAX_DATAGRAM, "{:?} at its largest is {n} bytes", Kind::$kind);
            }
            assert_eq!(largest(Kind::$kind).kind(), Kind::$kind);
        }
    )+};
}

fits! {
    plan_fits_576 => Plan,
    task_fits_576 => Task,
    status_fits_576 => Status,
    handover_fits_576 => Handover,
    stop_fits_576 => Stop,
    join_fits_576 => Join,
    leave_fits_576 => Leave,
    drive_cmd_fits_576 => DriveCmd,
    odometry_fits_576 => Odometry,
    range_scan_fits_576 => RangeScan,
    arm_cmd_fits_576 => ArmCmd,
    arm_sensors_fits_576 => ArmSensors,
    arm_state_fits_576 => ArmState,
    arm_setpoint_fits_576 => ArmSetpoint,
    telemetry_fits_576 => Telemetry,
}

#[test]
fn one_more_list_element_would_not_fit_where_lists_are_sized_to_the_limit() {
    // The Plan horizon, RangeScan and Telemetry are sized to use the datagram; adding one
    // element of their list must overflow 576 bytes, otherwise the bound wastes capacity.
    use palanquin_proto::{MAX_PLAN_SAMPLES, MAX_TELEMETRY_VALUES};
    let plan = datagram_len(&largest(Kind::Plan));
    assert!(plan + 24 > MAX_DATAGRAM, "plan {plan} + one sample fits");
    let tel = datagram_len(&largest(Kind::Telemetry));
    assert!(tel + 8 > MAX_DATAGRAM, "telemetry {tel} + one value fits");
    // And the plan horizon covers well over 0.5 s at 0.1 s spacing.
    const { assert!((MAX_PLAN_SAMPLES - 1) as f64 * 0.1 >= 1.5) };
    const { assert!(MAX_TELEMETRY_VALUES >= 32) };
}

#[test]
fn size_table_matches_docs() {
    let docs = [
        ("src/lib.rs", include_str!("../src/lib.rs")),
        ("README.md", include_str!("../README.md")),
    ];
    let rows = size_table_rows();
    for (file, text) in docs {
        // The rows of the table under the "## Datagram sizes" heading.
        let table: Vec<String> = text
            .lines()
            .map(|l| l.trim_start_matches("//!").trim().to_string())
            .skip_while(|l| l != "## Datagram sizes")
            .skip(1)
            .take_while(|l| !l.starts_with('#'))
            .filter(|l| {
                Kind::ALL
                    .iter()
                    .any(|k| l.starts_with(&format!("| {k:?} ")))
            })
            .collect();
        assert_eq!(
            table,
            rows,
            "size table in {file} is out of date; the measured rows are:\n{}",
            rows.join("\n")
        );
    }
}
