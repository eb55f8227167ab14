"""The servo plant as a pythonfmu3 FMU (FMI 3.0 co-simulation): an FMI 3.0 FMU made by
another exporter, with ServoPlant's variable names. The physics and the variables are
``tests/pythonfmu/pendulum.py``'s, the same as the pythonfmu (FMI 2.0) plant's; built by
``pythonfmu3 build -f PendulumPlant.py ../pythonfmu/pendulum.py`` (tests/test_pythonfmu3.py does).
"""

from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32

from pendulum import DEPENDENCIES, VARIABLES, Pendulum

TYPES = {float: Float64, int: Int32}


class PendulumPlant(Fmi3Slave, Pendulum):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "servo project tests"
        self.description = "Servo plant (pendulum) in Python: ServoPlant's variables, RK4 ported from rk4.rs"
        self.reset()
        self.time = 0.0
        # FMI 3.0 requires the independent variable.
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        for name, causality, variability, kind in VARIABLES:
            variable = TYPES[kind](name, causality=Fmi3Causality[causality], variability=Fmi3Variability[variability],
                                   getter=self.getter(name))
            self.register_variable(variable)

    def to_xml(self, model_options=dict()):
        # pythonfmu3 writes outputs without dependencies, which FMI 3.0 reads as "depends on
        # every input": declare DEPENDENCIES (by value reference in FMI 3.0). The initial
        # unknowns keep "depends on every known" (x depends on x0, for one).
        root = super().to_xml(model_options)
        vr = {v.name: v.value_reference for v in self.vars.values()}
        name = {v.value_reference: v.name for v in self.vars.values()}
        for unknown in root.iter("Output"):
            depends_on = DEPENDENCIES[name[int(unknown.get("valueReference"))]]
            unknown.set("dependencies", " ".join(str(vr[d]) for d in depends_on))
        return root

    def exit_initialization_mode(self):
        self.start()

    def do_step(self, current_time, step_size):
        self.advance(step_size)
        self.time = current_time + step_size
        return True
