//! The CSV files: one header row naming each column with its SI unit, then one row per sample.
//!
//! Numbers use Rust's shortest round-trip formatting, so a CSV value parses back to the exact
//! `f64` that was recorded; non-finite values appear as `NaN`, `inf`, `-inf`. Text fields are
//! quoted per RFC 4180 when needed.

use std::io::{self, Write};

use super::format::{csv_field, robot_name};
use crate::phases::MemberPhases;
use crate::record::{RobotSample, RunRecord};

/// Header of `robot-<name>.csv`; the column order matches [`robot`].
pub(crate) const ROBOT_HEADER: &str = "t_s,x_m,y_m,theta_rad,est_x_m,est_y_m,est_theta_rad,\
q_ref_x_m,q_ref_y_m,p_x_m,p_y_m,arm_x_m,arm_y_m,arm_theta_rad,fx_n,fy_n,mz_nm,\
fx_des_n,fy_des_n,mz_des_nm,cmd_vx_mps,cmd_vy_mps,cmd_omega_radps,\
ideal_vx_mps,ideal_vy_mps,ideal_omega_radps,leader,arm_est_x_m,arm_est_y_m,arm_est_theta_rad,\
mode";

/// Writes one robot's series.
pub(crate) fn robot(w: &mut impl Write, samples: &[RobotSample]) -> io::Result<()> {
    writeln!(w, "{ROBOT_HEADER}")?;
    for s in samples {
        write!(w, "{}", s.t)?;
        for group in [
            &s.pose[..],
            &s.estimate,
            &s.q_ref,
            &s.p_actual,
            &s.arm,
            &s.wrench,
            &s.wrench_desired,
            &s.cmd,
            &s.ideal,
        ] {
            for v in group {
                write!(w, ",{v}")?;
            }
        }
        write!(w, ",{}", s.leader)?;
        for v in &s.arm_est {
            write!(w, ",{v}")?;
        }
        writeln!(w, ",{}", s.mode)?;
    }
    Ok(())
}

/// Writes `object.csv`: the object's pose, the normal force at each robot's contact (one column
/// per robot, named after it) and the bending ratio.
pub(crate) fn object(w: &mut impl Write, rec: &RunRecord) -> io::Result<()> {
    let contacts = rec.robots.len();
    write!(w, "t_s,x_m,y_m,phi_rad")?;
    for r in &rec.robots[..contacts] {
        write!(w, ",normal_{}_n", r.name)?;
    }
    writeln!(w, ",bending_ratio")?;
    for o in &rec.object {
        write!(w, "{},{},{},{}", o.t, o.pose[0], o.pose[1], o.pose[2])?;
        for n in o
            .normal
            .iter()
            .chain(std::iter::repeat(&0.0))
            .take(contacts)
        {
            write!(w, ",{n}")?;
        }
        writeln!(w, ",{}", o.bending_ratio)?;
    }
    Ok(())
}

/// Writes `events.csv`: time, robot id and name ("team" for id 0), kind, detail.
pub(crate) fn events(w: &mut impl Write, rec: &RunRecord) -> io::Result<()> {
    writeln!(w, "t_s,robot_id,robot,kind,detail")?;
    for e in &rec.events {
        writeln!(
            w,
            "{},{},{},{},{}",
            e.t,
            e.robot,
            csv_field(&robot_name(&rec.robots, e.robot)),
            csv_field(&e.kind),
            csv_field(&e.detail)
        )?;
    }
    Ok(())
}

/// Writes `planned.csv`: every planned point of every robot's tracked point, plan frame.
pub(crate) fn planned(w: &mut impl Write, rec: &RunRecord) -> io::Result<()> {
    writeln!(w, "robot,x_m,y_m")?;
    for (info, path) in rec.robots.iter().zip(&rec.planned) {
        for p in path {
            writeln!(w, "{},{},{}", csv_field(&info.name), p[0], p[1])?;
        }
    }
    Ok(())
}

/// Writes `phases.csv`: one row per span of each member's phase timeline, members in the
/// timeline's order; `done_s` (when the member confirmed its part) is empty when it never did.
pub(crate) fn phases(
    w: &mut impl Write,
    rec: &RunRecord,
    timeline: &[MemberPhases],
) -> io::Result<()> {
    writeln!(w, "robot_id,robot,phase,start_s,end_s,done_s")?;
    for m in timeline {
        let name = robot_name(&rec.robots, m.robot);
        for s in &m.spans {
            write!(
                w,
                "{},{},{},{},{},",
                m.robot,
                csv_field(&name),
                csv_field(&s.phase),
                s.start_s,
                s.end_s
            )?;
            match s.done_s {
                Some(d) => writeln!(w, "{d}")?,
                None => writeln!(w)?,
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_rows_have_as_many_fields_as_the_header() {
        let s = RobotSample {
            t: 0.25,
            leader: 1,
            mode: 2,
            ..Default::default()
        };
        let mut out = Vec::new();
        robot(&mut out, &[s, s]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        let n = lines[0].split(',').count();
        assert_eq!(n, 31);
        assert!(lines[1..].iter().all(|l| l.split(',').count() == n));
        assert!(lines[1].starts_with("0.25,"));
        // ..., leader, the arm estimate (3), mode.
        assert!(lines[1].ends_with(",1,0,0,0,2"), "{}", lines[1]);
    }

    #[test]
    fn values_round_trip_exactly() {
        let s = RobotSample {
            t: 0.1 + 0.2,
            pose: [1.0 / 3.0, -2.5e-9, std::f64::consts::PI],
            ..Default::default()
        };
        let mut out = Vec::new();
        robot(&mut out, &[s]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let row: Vec<f64> = text
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(|f| f.parse().unwrap())
            .collect();
        assert_eq!(row[0], s.t);
        assert_eq!(&row[1..4], &s.pose);
    }
}
