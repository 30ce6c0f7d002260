//! ESC register addresses (ETG.1000.4 6) the master and the mock use.

/// ESC type.
pub const TYPE: u16 = 0x0000;
/// Configured station address.
pub const STATION: u16 = 0x0010;
/// DL status.
pub const DL_STATUS: u16 = 0x0110;
/// AL control.
pub const AL_CONTROL: u16 = 0x0120;
/// AL status.
pub const AL_STATUS: u16 = 0x0130;
/// AL status code.
pub const AL_CODE: u16 = 0x0134;
/// SII control/status.
pub const EEP_CONTROL: u16 = 0x0502;
/// SII address.
pub const EEP_ADDRESS: u16 = 0x0504;
/// SII data.
pub const EEP_DATA: u16 = 0x0508;
/// FMMU 0.
pub const FMMU0: u16 = 0x0600;
/// SyncManager 0.
pub const SM0: u16 = 0x0800;
/// DC receive time port 0.
pub const DC_TIME0: u16 = 0x0900;
/// DC system time.
pub const DC_SYSTIME: u16 = 0x0910;
/// DC receive time of the processing unit.
pub const DC_SOF: u16 = 0x0918;
/// DC system time offset.
pub const DC_OFFSET: u16 = 0x0920;
/// DC SYNC activation.
pub const DC_SYNC_ACT: u16 = 0x0981;
/// DC SYNC0 cycle time, ns.
pub const DC_CYCLE0: u16 = 0x09A0;
