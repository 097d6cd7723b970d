//! [`BleTransport`] over btleplug (BlueZ on Linux, CoreBluetooth, WinRT), on
//! the first adapter.
//!
//! On Linux btleplug talks to BlueZ over the D-Bus system bus: without a bus
//! `Manager::new()` fails at once, and with a bus but no BlueZ `adapters()`
//! fails; both become typed errors ([`BleError::NoSystemBus`],
//! [`BleError::NoAdapter`]) rather than panics.

use std::collections::HashMap;
use std::time::Duration;

use async_trait::async_trait;
use btleplug::api::{Central, CentralEvent, Manager as _, Peripheral as _};
use btleplug::platform::{Adapter, Manager, Peripheral};
use futures_util::StreamExt;
use tokio::sync::mpsc;
use uuid::Uuid;

use super::BleError;
use super::profile::MIN_ATT_MTU;
use super::transport::{BleTransport, NotificationStream, PeripheralInfo, ScanFilter};

/// How often a scan looks at what it has found so far.
const SCAN_POLL: Duration = Duration::from_millis(250);
/// Notifications buffered between btleplug and the driver (2.5 s at 100 Hz).
const CHANNEL_CAPACITY: usize = 256;

/// btleplug central on the host's first Bluetooth adapter.
pub struct BtleplugTransport {
    adapter: Adapter,
    /// Peripherals of the last scans by their id's text, since btleplug ids
    /// cannot be rebuilt from text.
    peripherals: HashMap<String, Peripheral>,
}

fn other(e: btleplug::Error) -> BleError {
    BleError::Bluetooth(e.to_string())
}

impl BtleplugTransport {
    /// Opens the first adapter. Needs a tokio runtime (btleplug spawns its D-Bus
    /// connection on it).
    pub async fn new() -> Result<BtleplugTransport, BleError> {
        let manager = Manager::new()
            .await
            .map_err(|e| BleError::NoSystemBus(e.to_string()))?;
        let adapters = manager
            .adapters()
            .await
            .map_err(|e| BleError::NoAdapter(format!("BlueZ did not answer: {e}")))?;
        let adapter = adapters
            .into_iter()
            .next()
            .ok_or_else(|| BleError::NoAdapter("the stack lists none".into()))?;
        Ok(BtleplugTransport {
            adapter,
            peripherals: HashMap::new(),
        })
    }

    fn peripheral(&self, id: &str) -> Result<&Peripheral, BleError> {
        self.peripherals
            .get(id)
            .ok_or_else(|| BleError::UnknownPeripheral(id.to_string()))
    }

    async fn matching(&mut self, filter: &ScanFilter) -> Result<Vec<PeripheralInfo>, BleError> {
        let mut found = Vec::new();
        for p in self.adapter.peripherals().await.map_err(other)? {
            // A peripheral that vanished between listing and asking is skipped.
            let Ok(Some(props)) = p.properties().await else {
                continue;
            };
            let info = PeripheralInfo {
                id: p.id().to_string(),
                name: props.local_name.or(props.advertisement_name),
                services: props.services,
            };
            if filter.matches(&info) {
                self.peripherals.insert(info.id.clone(), p);
                found.push(info);
            }
        }
        Ok(found)
    }
}

#[async_trait]
impl BleTransport for BtleplugTransport {
    async fn scan(
        &mut self,
        filter: &ScanFilter,
        timeout: Duration,
    ) -> Result<Vec<PeripheralInfo>, BleError> {
        let scan_filter = btleplug::api::ScanFilter {
            services: filter.service.into_iter().collect(),
        };
        self.adapter.start_scan(scan_filter).await.map_err(other)?;
        let deadline = tokio::time::Instant::now() + timeout;
        let found = loop {
            let found = self.matching(filter).await?;
            if !found.is_empty() || tokio::time::Instant::now() >= deadline {
                break found;
            }
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            tokio::time::sleep(SCAN_POLL.min(left)).await;
        };
        // A scan left running slows connections on some controllers.
        if let Err(e) = self.adapter.stop_scan().await {
            tracing::debug!("stopping the scan: {e}");
        }
        Ok(found)
    }

    async fn connect(&mut self, id: &str) -> Result<(), BleError> {
        let p = self.peripheral(id)?;
        p.connect().await.map_err(other)?;
        p.discover_services().await.map_err(other)?;
        let mtu = p.mtu();
        if mtu < MIN_ATT_MTU {
            tracing::warn!(
                "ATT MTU {mtu} on {id}: frames need {MIN_ATT_MTU}, notifications will be truncated"
            );
        }
        Ok(())
    }

    async fn subscribe(
        &mut self,
        id: &str,
        characteristic: Uuid,
    ) -> Result<NotificationStream, BleError> {
        let p = self.peripheral(id)?.clone();
        let c = p
            .characteristics()
            .into_iter()
            .find(|c| c.uuid == characteristic)
            .ok_or_else(|| BleError::NoCharacteristic {
                characteristic,
                peripheral: id.to_string(),
            })?;
        // Listen for disconnection before subscribing, so that a loss right
        // after cannot be missed.
        let mut events = self.adapter.events().await.map_err(other)?;
        let mut notifications = p.notifications().await.map_err(other)?;
        p.subscribe(&c).await.map_err(other)?;
        let (tx, rx) = mpsc::channel(CHANNEL_CAPACITY);
        let pid = p.id();
        tokio::spawn(async move {
            // BlueZ's notification stream does not end on disconnection: the
            // adapter's event tells; dropping `tx` closes the driver's stream.
            loop {
                tokio::select! {
                    n = notifications.next() => match n {
                        Some(n) if n.uuid == characteristic => {
                            if tx.send(n.value).await.is_err() {
                                break;
                            }
                        }
                        Some(_) => {}
                        None => break,
                    },
                    e = events.next() => match e {
                        Some(CentralEvent::DeviceDisconnected(d)) if d == pid => break,
                        Some(_) => {}
                        None => break,
                    },
                }
            }
        });
        Ok(rx)
    }

    async fn disconnect(&mut self, id: &str) -> Result<(), BleError> {
        self.peripheral(id)?.disconnect().await.map_err(other)
    }
}
