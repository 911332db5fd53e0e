//! Sender ids, the one home of the numbering every link uses: on the team bus a robot is its
//! member id `n` (1..=255); on a robot's hardware links (plant <-> arm-fw <-> robotd) the plant
//! is [`PLANT_ID`], robotd is `n`, and the arm-fw of member `n` is [`arm_fw_id`]`(n)`. The
//! ranges never overlap, so a verifier's roster tells them apart.

/// The highest member id.
pub const MAX_MEMBER_ID: u16 = 255;
/// Sender id of the plant on the hardware links.
pub const PLANT_ID: u16 = 512;
/// The arm-fw of member `n` sends as `ARM_FW_ID_BASE + n`.
pub const ARM_FW_ID_BASE: u16 = 256;

/// The sender id of member `member`'s arm-fw (`member` is 1..=255).
pub const fn arm_fw_id(member: u16) -> u16 {
    ARM_FW_ID_BASE + member
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_of_members_plant_and_arm_fws_never_collide() {
        for n in 1..=MAX_MEMBER_ID {
            let fw = arm_fw_id(n);
            assert!(
                fw > MAX_MEMBER_ID && fw != PLANT_ID,
                "member {n}: arm-fw id {fw}"
            );
        }
        assert!(PLANT_ID > arm_fw_id(MAX_MEMBER_ID));
    }
}
