"""Bad inputs raise ValueError naming the problem and the valid range or names."""
import numpy as np
import pytest

from hydro.ism import ThermalModel, equilibrium_curve, implicit_step
from hydro.ism.abundances import abundances
from hydro.ism.tables import element_cooling

M = ThermalModel("D")


@pytest.mark.parametrize("T", [5.0, 2e9, np.nan])
def test_temperature_outside_tables(T):
    with pytest.raises(ValueError, match=r"T|temperature"):
        M.rates(1.0, T)


def test_temperature_message_names_range():
    with pytest.raises(ValueError, match=r"outside the cooling tables' range \[10, 8\.9"):
        M.rates(1.0, [100.0, 5.0])


@pytest.mark.parametrize("n", [-1.0, 0.0, np.inf])
def test_bad_density(n):
    with pytest.raises(ValueError, match="n_H"):
        M.rates(n, 100.0)
    with pytest.raises(ValueError, match="n_H"):
        implicit_step(M, n, 1e10, T=100.0)


def test_unknown_model_and_set():
    with pytest.raises(ValueError, match=r"unknown thermal model 'E'.*'dalgarno-mccray'"):
        ThermalModel("E")
    with pytest.raises(ValueError, match=r"unknown abundance set 'lunar'.*'C-depl'"):
        ThermalModel("D", abundances="lunar")
    with pytest.raises(ValueError, match="unknown abundance set"):
        abundances("lunar")
    with pytest.raises(ValueError, match="unknown element"):
        element_cooling(100.0, "Mg")


def test_inconsistent_model_options():
    with pytest.raises(ValueError, match="solves for x_e"):
        ThermalModel("D", x_e=0.1)
    with pytest.raises(ValueError, match="eps can only be chosen"):
        ThermalModel("A", eps=0.03)
    with pytest.raises(ValueError, match="'full'"):
        ThermalModel("dalgarno-mccray", eps="half")
    with pytest.raises(ValueError, match="x_e"):
        ThermalModel("dalgarno-mccray", x_e=-0.1)


@pytest.mark.parametrize("kw", [{"G0": -1.0}, {"Z": -0.5}, {"zeta_cr": -1e-17}])
def test_negative_parameters(kw):
    with pytest.raises(ValueError, match=list(kw)[0]):
        ThermalModel("D", **kw)


def test_integrator_input_errors():
    with pytest.raises(ValueError, match="dt"):
        implicit_step(M, 1.0, -1.0, T=100.0)
    with pytest.raises(ValueError, match="exactly one"):
        implicit_step(M, 1.0, 1.0)
    with pytest.raises(ValueError, match="T must be finite"):
        implicit_step(M, 1.0, 1.0, T=np.nan)
    with pytest.raises(ValueError, match="shapes"):
        implicit_step(M, np.ones(3), 1.0, T=np.ones(4))


def test_curve_input_errors():
    with pytest.raises(ValueError, match="increasing"):
        equilibrium_curve(M, n=np.array([1.0, 0.1, 10.0]))
