//! What `listen` and `inspect` print of the devices that have more than one
//! of them: an Xbus tracker and the BLE insoles.

pub mod ble;
pub mod xbus;
