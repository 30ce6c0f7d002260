//! Where a mock slave's ESC keeps its mailboxes and process data: the addresses its SII
//! advertises (`sii`) and its SyncManagers check (`esc`).

/// SM0: the mailbox the master writes.
pub const MBX_OUT: u16 = 0x1000;
/// SM1: the mailbox the master reads.
pub const MBX_IN: u16 = 0x1080;
/// Mailbox size, bytes.
pub const MBX_LEN: u16 = 128;
/// SM2: outputs (RxPDO).
pub const PD_OUT: u16 = 0x1100;
/// SM3: inputs (TxPDO).
pub const PD_IN: u16 = 0x1180;
