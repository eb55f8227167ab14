import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def load(filename, instance_name):
    md = read_model_description(filename)
    unzipdir = extract(filename)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=instance_name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr, unzipdir


plant, pvr, plant_dir = load("dist/ServoPlant.fmu", "plant")
ident, ivr, ident_dir = load("dist/ServoIdentifier.fmu", "identifier")

for fmu in (plant, ident):
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()   # set parameters here, e.g. fmu.setReal([vr], [value])
    fmu.exitInitializationMode()

# Either order of the exchange gives the same run: with the identifier's default u_delay = 1
# its u at t_k is the command computed at t_k-1 (the model side is delayed alike).
outputs_first = "outputs-first" in sys.argv[1:]
h, n = 1e-3, 60_000                 # 1 ms steps, 60 s: the paper's identification run
for k in range(n + 1):
    x, = plant.getReal([pvr["x"]])  # measured position
    if outputs_first:               # as masters that read every output, then set every input
        u, = ident.getReal([ivr["u"]])
        ident.setReal([ivr["x"]], [x])
    else:                           # sequential: x first, then u
        ident.setReal([ivr["x"]], [x])
        u, = ident.getReal([ivr["u"]])
    plant.setReal([pvr["u"]], [u])
    if k == n:
        break
    plant.doStep(k * h, h)
    ident.doStep(k * h, h)

names = ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"]
for name, value in zip(names, ident.getReal([ivr[name] for name in names])):
    print(f"{name:10s} {value:10.6f}")   # the plant has gamma1 = 26, gamma2 = 10, b = 3

for fmu in (plant, ident):
    fmu.terminate()
    fmu.freeInstance()
shutil.rmtree(plant_dir)
shutil.rmtree(ident_dir)
