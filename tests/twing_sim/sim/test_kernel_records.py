"""The compiled step's named records (issue 16 item 3): every record is built by name, has no
defaults (a missing field fails loudly instead of shifting the others), the models'
``kernel_args()`` fill each field from the model attribute of the same name, the stage
derivative through the records equals the numpy chain of the same models, and a fixed run
reproduces the figures of the positional-argument kernel it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from twing_sim.database import cache as aero_cache
from twing_sim.database.lookup import (
    LOOKUP_TABLES_FIELDS,
    BodyAirInputs,
    LookupInputs,
    LookupPoint,
    LookupScratch,
    LookupTables,
    TableGrid,
)
from twing_sim.plant.actuators import ActuatorKernel
from twing_sim.plant.atmosphere import isa
from twing_sim.plant.engine import EngineKernel, rotor_momentum
from twing_sim.plant.ground import BodyMotion, GroundKernel, ground_contact
from twing_sim.plant.quaternion import quat_to_matrix
from twing_sim.plant.rigid_body import BodyLoads, RigidBodyKernel, state_derivative
from twing_sim.plant.wind import Gust, WindKernel, WindKernelParams, WindKernelState, WindParams
from twing_sim.sim.kernel import (
    PLANT_PARAMS_FIELDS,
    KernelData,
    LoadsScratch,
    PlantParams,
    Scratch,
    StageInputs,
    StageScratch,
    VehicleArrays,
    stage_derivative,
)
from twing_sim.sim.log import LogBlock
from twing_sim.sim.simulator import Commands, Simulator

RECORDS = (VehicleArrays, StageInputs, LoadsScratch, StageScratch, Scratch,
           KernelData, LogBlock, GroundKernel, BodyMotion, WindKernelParams, WindKernelState,
           WindKernel, RigidBodyKernel, BodyLoads, EngineKernel, ActuatorKernel, TableGrid,
           LookupInputs, LookupPoint, LookupScratch, BodyAirInputs)


@pytest.fixture(scope="module")
def database():
    return aero_cache.test_database()


@pytest.mark.parametrize("record", RECORDS, ids=lambda r: r.__name__)
def test_a_record_missing_a_field_fails(record):
    """No field has a default: a record built without one raises, it cannot run the kernel
    with the remaining values in shifted places."""
    assert not record._field_defaults
    with pytest.raises(TypeError):
        record(*range(len(record._fields) - 1))


@pytest.mark.parametrize("record, fields", [(PlantParams, PLANT_PARAMS_FIELDS),
                                             (LookupTables, LOOKUP_TABLES_FIELDS)],
                         ids=["PlantParams", "LookupTables"])
def test_a_structref_record_missing_a_field_fails(record, fields):
    """The structref records (one reference however many arrays) likewise take every field."""
    with pytest.raises(Exception, match="missing a required argument"):
        record(*range(len(fields) - 1))


def test_kernel_args_fill_fields_from_the_same_named_attributes(database):
    sim = Simulator.from_vehicle("twing", database=database, seed=1, record=False)
    wind = WindParams.from_config(speed_mps=2.0, direction_from_deg=10.0, batch=1)
    models = ((sim.rigid_body, RigidBodyKernel), (sim.engines, EngineKernel),
              (sim.actuators, ActuatorKernel), (sim.ground, GroundKernel),
              (wind, WindKernelParams))
    for model, record in models:
        args = model.kernel_args()
        assert type(args) is record
        for name in record._fields:
            if name == "ground_z_ned_m" and record is WindKernelParams:
                assert args.ground_z_ned_m == 0.0
                continue
            assert np.array_equal(getattr(args, name), getattr(model, name)), name
    assert isinstance(sim.kernel_plant(), PlantParams)


def test_stage_loads_equal_the_numpy_chain_of_the_models(database):
    """``stage_derivative`` (the derivative trim and the RK4 stages evaluate) against the numpy
    wrappers of the same models: aero lookup at R^T (v - wind) and the ISA density ratio,
    ground contact, rotor momentum, the variation (aero scale, mass scale, CG offset) and the
    rigid-body derivative. One vehicle in the air, one on its feet."""
    sim = Simulator.from_vehicle("twing", batch=2, database=database, seed=[1, 2], record=False,
                                 origin_altitude_m=500.0)
    sim.set_variation(mass_scale=[1.0, 1.2], aero_scale=[1.0, 0.9],
                      cg_offset_m=[[0.0, 0.0, 0.0], [0.01, -0.005, 0.02]])
    x = np.array([sim.standing_state(), sim.standing_state()])
    x[0, 2] -= 30.0
    x[:, 3:6] = [[4.0, -1.0, 0.5], [0.2, 0.1, 0.05]]
    x[:, 10:13] = [[0.3, -0.2, 0.1], [0.05, 0.1, -0.02]]
    wind = np.array([[1.0, 2.0, -0.3], [0.0, -1.0, 0.0]])
    thr = np.array([[0.6, 0.55], [0.3, 0.35]])
    defl = np.array([[0.05, -0.05, 0.1, -0.02], [0.0, 0.1, -0.1, 0.0]])
    k, rpm, oot = stage_derivative(sim.kernel_plant(), x, wind, thr, defl, sim.variation)

    vb = np.einsum("nji,nj->ni", quat_to_matrix(x[:, 6:10]), x[:, 3:6] - wind)
    rho = isa(500.0 - x[:, 2], geometric=True).density_kgpm3
    aero = sim.tables.forces(vb, x[:, 10:13], thr, defl, density_kgpm3=rho)
    contact = ground_contact(sim.ground, x[:, 0:3], x[:, 3:6], x[:, 6:10], x[:, 10:13])
    assert np.all(contact.force_body_N[0] == 0.0) and np.any(contact.force_body_N[1] != 0.0)
    a, s, d = np.array([1.0, 0.9]), np.array([1.0, 1.2]), sim.variation[:, 2:5]
    fa = a[:, None] * aero.force_body_N
    force = (fa + contact.force_body_N) / s[:, None]
    moment = (a[:, None] * aero.moment_body_Nm - np.cross(d, fa)
              + contact.moment_body_Nm) / s[:, None]
    h = rotor_momentum(aero.rpm, sim.engines) / s[:, None]
    ref = state_derivative(x, force, moment, sim.rigid_body, h)
    np.testing.assert_allclose(k, ref, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(rpm, aero.rpm, rtol=1e-13)
    assert np.array_equal(oot, aero.out_of_table)


# Final states of a fixed run (wind, gust, moderate turbulence, feet near the ground, variation,
# sensors) on the test database (928-condition test envelope). The named-record kernel
# reproduced the positional-argument kernel it replaced (commit 97f05ba) bit for bit on the
# solver-0.3.0 database; these values were recorded with the same kernel when the database
# changed, last at solver 0.4.4 (its rate derivatives moved up to 3e-5 of these states).
SINGLE_X = [0.017929621308520927, 0.02884722480918996, -0.6234808774545905,
            -0.025774981723634814, 0.12759572590471416, -0.08102907478914352, 0.7089667481736356,
            0.019229461739778728, 0.7048177480893006, -0.015110253592388689, 0.23022434976377695,
            -0.11910635306904789, 0.011759892149304133]
BATCH_X = [[0.08835326248632971, 0.11503046486990366, -0.6353439535978919, 0.4276684196824677,
            0.5033988792422971, -0.16324685323914298, 0.6948365962349126, 0.015998107639952113,
            0.7183894221520254, -0.029373512297662795, 0.26796845766021576, 0.24299957694243898,
            -0.15293685031273954],
           [0.24009655516506714, 0.07818159069655803, -0.6125543772373383, 0.722934782821397,
            0.28240058535361134, -0.0013331607570925275, 0.7063361183545722, 0.05984984839688343,
            0.702736929306279, -0.06056477312636251, 0.5561216920573374, 0.00511521743396634,
            -0.0014206967741583177],
           [0.027015950639920218, 0.058887308721366265, -0.7308403582453321, 0.23874080341161288,
            0.3646906538796423, -0.6103501426687805, 0.7464135891008865, 0.06606861726297812,
            0.6621833343522686, -0.0038630977987632415, 0.369263596350908, -0.6002886305864138,
            0.34266058976291275]]


@pytest.mark.parametrize("batch, parallel", [(None, None), (3, False), (3, True)])
def test_run_reproduces_the_positional_kernel(database, batch, parallel):
    n = 1 if batch is None else batch
    wind = WindParams.from_config(speed_mps=4.0, direction_from_deg=250.0, turbulence="moderate",
                                  gusts=[Gust(0.2, 0.4, (1.0, -2.0, 0.5))], batch=n)
    sim = Simulator.from_vehicle("twing", batch=batch, dt=0.004, seed=7, database=database,
                                 wind=wind, parallel=parallel, sensors=True)
    if batch:
        sim.set_variation(mass_scale=[1.0, 1.1, 0.9], aero_scale=[1.0, 0.95, 1.05],
                          cg_offset_m=[[0, 0, 0], [0.01, -0.01, 0.0], [0.0, 0.02, 0.01]])
    cmd = Commands(throttle=[0.62, 0.6], surfaces_rad=(0.05, -0.05, 0.03, -0.03))
    sim.run(150, cmd)
    for _ in range(20):
        sim.step(cmd)
    log = sim.log()
    # exact on the machine that recorded them; the tolerance allows another libm's last bits
    np.testing.assert_allclose(sim.state_array, [SINGLE_X] if batch is None else BATCH_X,
                               rtol=1e-9, atol=1e-12)
    assert int(log["out_of_table"].sum()) == (528 if batch is None else 3168)
