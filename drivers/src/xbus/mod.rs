//! Xbus serial protocol of Xsens MTi/MTw trackers (placeholder; being written).
