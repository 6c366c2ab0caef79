"""ArduPilot Rover custom modes (``HEARTBEAT.custom_mode``) the guidance uses."""

MODE_MANUAL = 0
MODE_HOLD = 4
MODE_AUTO = 10
MODE_RTL = 11
MODE_GUIDED = 15
MODE_NAMES = {
    MODE_MANUAL: "MANUAL",
    MODE_HOLD: "HOLD",
    MODE_AUTO: "AUTO",
    MODE_RTL: "RTL",
    MODE_GUIDED: "GUIDED",
}
