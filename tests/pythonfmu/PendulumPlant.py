"""The servo plant as a pythonfmu FMU (FMI 2.0): an FMU made by another exporter, with
ServoPlant's variable names, for checking that the harness imports foreign FMUs correctly.
The physics and the variables are ``pendulum.py``'s (shared with the pythonfmu3 plant of
``tests/pythonfmu3/``); built by ``pythonfmu build -f PendulumPlant.py pendulum.py``
(tests/test_pythonfmu.py does).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

from pendulum import DEPENDENCIES, VARIABLES, Pendulum

TYPES = {float: Real, int: Integer}


class PendulumPlant(Fmi2Slave, Pendulum):
    author = "servo project tests"
    description = "Servo plant (pendulum) in Python: ServoPlant's variables, RK4 ported from rk4.rs"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.reset()
        for name, causality, variability, kind in VARIABLES:
            variable = TYPES[kind](name, causality=Fmi2Causality[causality], variability=Fmi2Variability[variability],
                                   getter=self.getter(name))
            self.register_variable(variable)

    def to_xml(self, model_options=dict()):
        # pythonfmu lists outputs without dependencies, which FMI 2.0 reads as "depends on
        # every input": declare DEPENDENCIES (ModelStructure indices count from 1).
        root = super().to_xml(model_options)
        variables = list(self.vars.values())
        index = {v.name: i + 1 for i, v in enumerate(variables)}
        for unknown in root.iter("Unknown"):
            name = variables[int(unknown.get("index")) - 1].name
            unknown.set("dependencies", " ".join(str(index[d]) for d in DEPENDENCIES[name]))
        return root

    def exit_initialization_mode(self):
        self.start()

    def do_step(self, current_time, step_size):
        self.advance(step_size)
        return True
