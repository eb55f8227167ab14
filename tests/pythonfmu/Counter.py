"""A small FMU of another shape for the harness's `info` and `run`: no Real variable at all,
only Integer and Boolean inputs and outputs, and a String parameter.

    count   (output, Integer)  start_count + the sum of `increment` over the steps taken
                               while `enable` was true; `wrap` > 0 wraps it modulo `wrap`
    even    (output, Boolean)  count is even
    tag     (output, Integer)  len(label)
    increment (input, Integer), enable (input, Boolean)
    start_count, wrap (parameters, Integer), label (parameter, String)

Built by ``pythonfmu build -f Counter.py`` (tests/test_pythonfmu.py does).
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, String


class Counter(Fmi2Slave):
    author = "servo project tests"
    description = "Integer and Boolean signals, a String parameter"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.count = 0
        self.even = True
        self.increment = 1
        self.enable = True
        self.start_count = 0
        self.wrap = 0
        self.label = "none"
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("even", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Integer("tag", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       getter=lambda: len(self.label)))
        self.register_variable(Integer("increment", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("enable", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        self.register_variable(Integer("start_count", **par))
        self.register_variable(Integer("wrap", **par))
        self.register_variable(String("label", **par))

    def to_xml(self, model_options=dict()):
        # pythonfmu writes no dependencies, i.e. every output depends on every input; these
        # outputs depend on the state only.
        root = super().to_xml(model_options)
        for unknown in root.iter("Unknown"):
            unknown.set("dependencies", "")
        return root

    def exit_initialization_mode(self):
        self.count = int(self.start_count)
        self.even = self.count % 2 == 0

    def do_step(self, current_time, step_size):
        if self.enable:
            self.count += int(self.increment)
            if self.wrap > 0:
                self.count %= self.wrap
        self.even = self.count % 2 == 0
        return True
