import shutil

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave


def load(filename, instance_name):
    md = read_model_description(filename)
    unzipdir = extract(filename)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,   # md.guid: the instantiationToken
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=instance_name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr, unzipdir


plant, pvr, plant_dir = load("dist/fmi3/ServoPlant.fmu", "plant")
ident, ivr, ident_dir = load("dist/fmi3/ServoIdentifier.fmu", "identifier")

for fmu in (plant, ident):
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)  # set parameters here: fmu.setFloat64([vr], [value])
    fmu.exitInitializationMode()

h, n = 1e-3, 60_000
for k in range(n + 1):
    x, = plant.getFloat64([pvr["x"]])
    ident.setFloat64([ivr["x"]], [x])
    u, = ident.getFloat64([ivr["u"]])
    plant.setFloat64([pvr["u"]], [u])
    if k == n:
        break
    plant.doStep(k * h, h)
    ident.doStep(k * h, h)

names = ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"]
for name, value in zip(names, ident.getFloat64([ivr[name] for name in names])):
    print(f"{name:10s} {value:10.6f}")   # the plant has gamma1 = 26, gamma2 = 10, b = 3

for fmu in (plant, ident):
    fmu.terminate()
    fmu.freeInstance()
shutil.rmtree(plant_dir)
shutil.rmtree(ident_dir)
