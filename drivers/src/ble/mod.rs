//! Bluetooth LE pressure insoles.
//!
//! Moticon publishes no GATT description of its insoles (direct BLE access is
//! through its licensed SDK), so the driver targets a documented profile of
//! our own, [`profile`] (also `docs/ble-profile.md`), which the simulator
//! implements; a vendor profile plugs in as another [`InsoleDecoder`].
//!
//! Without features this module holds the pure parts: the profile's frame
//! (62 bytes, little-endian, CRC-16/CCITT-FALSE; needs an ATT MTU of at least
//! 65) and the decoders. With the `ble` feature it adds:
//! - [`BleTransport`], the small async central trait the driver needs (scan,
//!   connect, subscribe, disconnect), implemented by the simulator and, with
//!   the `mock` feature, mocked (`MockBleTransport`);
//! - [`BtleplugTransport`], that trait over btleplug on the first adapter;
//! - [`BleInsoleDriver`], which scans by name or service, connects, subscribes,
//!   decodes, counts (sequence numbers through [`crate::SequenceTracker`]) and
//!   reconnects with backoff after a loss.

pub mod decoder;
pub mod profile;

pub use decoder::{DecodedFrame, InsoleDecoder, UnderfootDecoder};
pub use profile::{FRAME_LEN, FrameError, InsoleFrame, MIN_ATT_MTU};

#[cfg(feature = "ble")]
pub mod btleplug_transport;
#[cfg(feature = "ble")]
pub mod driver;
#[cfg(feature = "ble")]
pub mod transport;

#[cfg(feature = "ble")]
pub use btleplug_transport::BtleplugTransport;
#[cfg(feature = "ble")]
pub use driver::{Backoff, BleConfig, BleInsoleDriver, BleSample};
#[cfg(feature = "mock")]
pub use transport::MockBleTransport;
#[cfg(feature = "ble")]
pub use transport::{BleTransport, NotificationStream, PeripheralInfo, ScanFilter};
#[cfg(feature = "ble")]
pub use uuid::Uuid;

/// Why the BLE link could not be made or kept.
#[cfg(feature = "ble")]
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BleError {
    #[error("no D-Bus system bus (is BlueZ running?): {0}")]
    NoSystemBus(String),
    #[error("no Bluetooth adapter: {0}")]
    NoAdapter(String),
    #[error("no insole found matching {filter} within a {scan:?} scan")]
    NotFound {
        filter: String,
        scan: std::time::Duration,
    },
    #[error("peripheral {0} is not known (not found by a scan)")]
    UnknownPeripheral(String),
    #[error("characteristic {characteristic} not found on {peripheral}")]
    NoCharacteristic {
        characteristic: uuid::Uuid,
        peripheral: String,
    },
    #[error("Bluetooth: {0}")]
    Bluetooth(String),
    #[error("BLE link lost and {attempts} reconnection attempts failed; last: {last}")]
    ReconnectsExhausted { attempts: u32, last: String },
}
