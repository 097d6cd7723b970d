//! Xbus message IDs and device error codes. A device acknowledges a request
//! with the request's ID + 1 ([`ack`]).

pub const REQ_DID: u8 = 0x00;
/// The reply to ReqDID: the device ID as a big-endian u32.
pub const DEVICE_ID: u8 = 0x01;
pub const GO_TO_MEASUREMENT: u8 = 0x10;
pub const GO_TO_MEASUREMENT_ACK: u8 = 0x11;
pub const REQ_FW_REV: u8 = 0x12;
/// The reply to ReqFWRev: major, minor, revision (one byte each).
pub const FIRMWARE_REV: u8 = 0x13;
pub const SET_BAUDRATE: u8 = 0x18;
pub const SET_BAUDRATE_ACK: u8 = 0x19;
pub const GO_TO_CONFIG: u8 = 0x30;
pub const GO_TO_CONFIG_ACK: u8 = 0x31;
pub const MTDATA2: u8 = 0x36;
/// Sent by a device after power-on; the host answers with [`WAKE_UP_ACK`] to
/// keep it in configuration mode.
pub const WAKE_UP: u8 = 0x3E;
pub const WAKE_UP_ACK: u8 = 0x3F;
pub const RESET: u8 = 0x40;
pub const RESET_ACK: u8 = 0x41;
/// A device error: one data byte, the error code ([`error_name`]).
pub const ERROR: u8 = 0x42;
pub const SET_OUTPUT_CONFIGURATION: u8 = 0xC0;
/// Carries the settings the device applied (same layout as the request).
pub const SET_OUTPUT_CONFIGURATION_ACK: u8 = 0xC1;

/// The acknowledgement of a request.
pub const fn ack(request: u8) -> u8 {
    request.wrapping_add(1)
}

/// The name of a message ID, for logs and errors.
pub fn name(id: u8) -> &'static str {
    match id {
        REQ_DID => "ReqDID",
        DEVICE_ID => "DeviceID",
        GO_TO_MEASUREMENT => "GoToMeasurement",
        GO_TO_MEASUREMENT_ACK => "GoToMeasurementAck",
        REQ_FW_REV => "ReqFWRev",
        FIRMWARE_REV => "FirmwareRev",
        SET_BAUDRATE => "SetBaudrate",
        SET_BAUDRATE_ACK => "SetBaudrateAck",
        GO_TO_CONFIG => "GoToConfig",
        GO_TO_CONFIG_ACK => "GoToConfigAck",
        MTDATA2 => "MTData2",
        WAKE_UP => "WakeUp",
        WAKE_UP_ACK => "WakeUpAck",
        RESET => "Reset",
        RESET_ACK => "ResetAck",
        ERROR => "Error",
        SET_OUTPUT_CONFIGURATION => "SetOutputConfiguration",
        SET_OUTPUT_CONFIGURATION_ACK => "SetOutputConfigurationAck",
        _ => "unknown",
    }
}

/// Error code: a period out of range.
pub const ERR_INVALID_PERIOD: u8 = 0x03;
/// Error code: the message is unknown or malformed.
pub const ERR_INVALID_MESSAGE: u8 = 0x04;
pub const ERR_TIMER_OVERFLOW: u8 = 0x1E;
pub const ERR_BAUDRATE: u8 = 0x20;
pub const ERR_INVALID_PARAMETER: u8 = 0x21;
pub const ERR_DEVICE: u8 = 0x28;

/// The name of a device error code.
pub fn error_name(code: u8) -> &'static str {
    match code {
        ERR_INVALID_PERIOD => "invalid period",
        ERR_INVALID_MESSAGE => "invalid message",
        ERR_TIMER_OVERFLOW => "timer overflow",
        ERR_BAUDRATE => "invalid baud rate",
        ERR_INVALID_PARAMETER => "invalid parameter",
        ERR_DEVICE => "device error",
        _ => "unknown error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acknowledgements_are_the_request_plus_one() {
        assert_eq!(ack(GO_TO_CONFIG), GO_TO_CONFIG_ACK);
        assert_eq!(ack(GO_TO_MEASUREMENT), GO_TO_MEASUREMENT_ACK);
        assert_eq!(ack(SET_OUTPUT_CONFIGURATION), SET_OUTPUT_CONFIGURATION_ACK);
        assert_eq!(ack(REQ_DID), DEVICE_ID);
        assert_eq!(name(MTDATA2), "MTData2");
        assert_eq!(error_name(0x04), "invalid message");
    }
}
