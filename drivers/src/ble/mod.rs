//! Bluetooth LE insoles (placeholder; being written).
