//! Our small BLE central trait: what the driver needs of a Bluetooth stack and
//! nothing more, so that tests mock it and the simulator implements it.
//! btleplug's own traits (async, with associated types) are wrapped by
//! [`super::BtleplugTransport`].

use std::time::Duration;

use async_trait::async_trait;
use uuid::Uuid;

use super::BleError;

/// What to look for while scanning; both criteria must hold where given.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ScanFilter {
    /// Advertised local name, or its prefix.
    pub name: Option<String>,
    /// An advertised service UUID.
    pub service: Option<Uuid>,
}

impl ScanFilter {
    /// Our profile's service, any name.
    pub fn underfoot() -> ScanFilter {
        ScanFilter {
            name: None,
            service: Some(Uuid::from_u128(super::profile::SERVICE_UUID)),
        }
    }

    /// Whether a peripheral passes: the name starts with `name` and the
    /// advertised services include `service`.
    pub fn matches(&self, p: &PeripheralInfo) -> bool {
        let name_ok = match &self.name {
            None => true,
            Some(want) => p.name.as_deref().is_some_and(|n| n.starts_with(want)),
        };
        let service_ok = self.service.is_none_or(|s| p.services.contains(&s));
        name_ok && service_ok
    }
}

impl std::fmt::Display for ScanFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.name, &self.service) {
            (None, None) => write!(f, "any peripheral"),
            (Some(n), None) => write!(f, "name {n:?}"),
            (None, Some(s)) => write!(f, "service {s}"),
            (Some(n), Some(s)) => write!(f, "name {n:?} and service {s}"),
        }
    }
}

/// A peripheral seen while scanning.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PeripheralInfo {
    /// The stack's identifier (a BlueZ object path, a MAC address), opaque here.
    pub id: String,
    pub name: Option<String>,
    pub services: Vec<Uuid>,
}

/// Notification payloads of one subscription, in arrival order. The sender
/// side closes the channel when the connection is lost.
pub type NotificationStream = tokio::sync::mpsc::Receiver<Vec<u8>>;

/// A BLE central as the driver sees it (with the `mock` feature, mockall's
/// `MockBleTransport` too).
#[cfg_attr(feature = "mock", mockall::automock)]
#[async_trait]
pub trait BleTransport: Send {
    /// Scans for up to `timeout` and returns the peripherals that pass `filter`
    /// (possibly none). May return early once one is found.
    async fn scan(
        &mut self,
        filter: &ScanFilter,
        timeout: Duration,
    ) -> Result<Vec<PeripheralInfo>, BleError>;
    /// Connects to a peripheral returned by the last scan and discovers its services.
    async fn connect(&mut self, id: &str) -> Result<(), BleError>;
    /// Enables notifications of `characteristic`; the stream closes on
    /// connection loss.
    async fn subscribe(
        &mut self,
        id: &str,
        characteristic: Uuid,
    ) -> Result<NotificationStream, BleError>;
    async fn disconnect(&mut self, id: &str) -> Result<(), BleError>;
}

/// A boxed transport is a transport, so that a recorder can take any of them
/// (BlueZ, a simulator, a mock) through one type.
#[async_trait]
impl<T: BleTransport + ?Sized> BleTransport for Box<T> {
    async fn scan(
        &mut self,
        filter: &ScanFilter,
        timeout: Duration,
    ) -> Result<Vec<PeripheralInfo>, BleError> {
        (**self).scan(filter, timeout).await
    }

    async fn connect(&mut self, id: &str) -> Result<(), BleError> {
        (**self).connect(id).await
    }

    async fn subscribe(
        &mut self,
        id: &str,
        characteristic: Uuid,
    ) -> Result<NotificationStream, BleError> {
        (**self).subscribe(id, characteristic).await
    }

    async fn disconnect(&mut self, id: &str) -> Result<(), BleError> {
        (**self).disconnect(id).await
    }
}
