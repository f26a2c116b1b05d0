# board_pwmdir.py - the PWM + direction H-bridge driver: board.py's motor for motor.driver "pwm_dir".
#
# Part of the board layer: a board wired to a two-input H-bridge (HBridge, in board.py)
# never loads it.
import machine

from board import effort_duty


class PwmDir:
    """PWM + direction H-bridge (DRV8838 PH/EN, Cytron; TB6612 with dir2 = the inverted AIN2).

    drive(effort), drive_u16(duty) and `duty` as HBridge's; the direction pins and the PWM
    are written only when they change."""

    def __init__(self, pwm, dir, freq, dir2=None, invert=False):
        self.p = machine.PWM(machine.Pin(pwm))
        self.p.freq(freq)
        self.d = machine.Pin(dir, machine.Pin.OUT, value=0)
        self.d2 = machine.Pin(dir2, machine.Pin.OUT, value=1) if dir2 is not None else None
        self.sign = -1 if invert else 1
        self._fwd = 0             # the level on dir now
        self.coast()

    def drive(self, effort):
        self.drive_u16(effort_duty(effort))

    def drive_u16(self, duty):
        if not -65535 <= duty <= 65535:
            raise ValueError("motor duty %r is outside [-65535, 65535]" % duty)
        self.duty = duty
        d = duty * self.sign
        fwd = 1 if d >= 0 else 0
        if fwd != self._fwd:
            self.d.value(fwd)
            if self.d2 is not None:
                self.d2.value(1 - fwd)
            self._fwd = fwd
        if d < 0:
            d = -d
        if d != self._p:
            self.p.duty_u16(d)
            self._p = d

    def coast(self):
        self.duty = 0
        self._p = 0
        self.p.duty_u16(0)

    brake = coast
    off = coast
