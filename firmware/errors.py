# errors.py - the words of the error and alarm tables (the codes are protocol.py's), imported by the first one.
#
# error:N and ALARM:N lines carry these words (docs/protocol.md lists both tables); a
# session that never sends a bad line or raises an alarm never loads them.
import protocol as proto

ERRORS = {
    proto.E_EXPECTED_LETTER: "expected a command letter",
    proto.E_BAD_NUMBER: "bad number format",
    proto.E_INVALID_STATEMENT: "invalid $ statement",
    proto.E_NEGATIVE: "negative value",
    proto.E_HOMING_DISABLED: "homing is disabled",
    proto.E_NOT_IDLE: "not idle",
    proto.E_LOCKED: "locked: alarm or jog",
    proto.E_LINE_TOO_LONG: "line too long",
    proto.E_TRAVEL: "travel exceeded",
    proto.E_BAD_JOG: "invalid jog command",
    proto.E_UNSUPPORTED: "unsupported or invalid g-code command",
    proto.E_MODAL: "modal group violation",
    proto.E_NO_FEED: "undefined feed rate",
    proto.E_NOT_INTEGER: "value must be an integer",
    proto.E_TWO_AXIS_COMMANDS: "two commands that both use axis words",
    proto.E_REPEATED_WORD: "repeated word",
    proto.E_NO_AXIS_WORDS: "no axis words",
    proto.E_BAD_LINE_NUMBER: "invalid line number",
    proto.E_MISSING_VALUE: "missing a required value word",
    proto.E_COORD_SYS: "unsupported coordinate system",
    proto.E_G53: "G53 only with G0 and G1",
    proto.E_UNUSED_AXIS: "axis words with no command that uses them",
    proto.E_BAD_TARGET: "invalid motion target",
    proto.E_UNUSED_VALUE: "unused value words",
    proto.E_UNKNOWN_COMMAND: "unknown command",
    proto.E_ARG_COUNT: "wrong number of arguments",
    proto.E_BAD_BYTE: "control byte in a line",
    proto.E_UNREACHABLE: "unreachable pose",
    proto.E_JOINT_LIMIT: "outside a joint limit",
    proto.E_SINGULAR: "singularity on the path",
    proto.E_TORQUE: "torque over a servo's stall torque",
    proto.E_NOT_FOUND: "not found",
    proto.E_FLASH: "flash write failed",
    proto.E_BAD_VALUE: "bad value",
    proto.E_BUSY: "busy",
    proto.E_INTERNAL: "internal error",
}

ALARMS = {
    proto.A_HARD_LIMIT: "end stop hit",
    proto.A_SOFT_LIMIT: "soft limit",
    proto.A_ABORT: "reset while in motion",
    proto.A_HOMING_FAIL: "homing failed: end stop not found",
    proto.A_ESTOP: "emergency stop",
    proto.A_STALL: "axis stall",
    proto.A_PARAMS: "bad parameters",
    proto.A_WATCHDOG: "watchdog reset",
    proto.A_INTERNAL: "internal error",
}
