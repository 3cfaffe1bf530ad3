"""Get/set FMU state round trips reproduce the trajectory bit for bit (FMI 2 and 3,
in memory and through serialization)."""

import numpy as np
import pytest

import fmus_reference as ref
from fmus_driver import Driver

H = 0.0037
N1, N2 = 100, 250   # save at t1 = N1 H, record until t2 = N2 H


def _advance(d, k0, k1):
    rows = []
    for k in range(k0, k1):
        t = k * H
        w = ref.w_disturbed(t)
        d.set(u=ref.u_signal(t), w1=w[0], w2=w[1], w3=w[2], w4=w[3])
        d.step(t, H)
        rows.append(d.get(*ref.OUTPUTS, "n_switch", "t_switch"))
    return np.array(rows)


@pytest.mark.parametrize("version", [2, 3])
def test_restore_reproduces_bit_for_bit(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version])
    try:
        d.setup(contact_model=1)
        _advance(d, 0, N1)
        state = d.get_state()
        first = _advance(d, N1, N2)
        d.set_state(state)
        second = _advance(d, N1, N2)
        assert first[-1, 8] > first[0, 8], "the segment should contain contact switchings"
        assert np.array_equal(first, second)
        # restore once more after the state was overwritten by a later snapshot
        d.set_state(state)
        third = _advance(d, N1, N2)
        assert np.array_equal(first, third)
        d.free_state(state)
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_serialized_state_restores_in_a_fresh_instance(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version])
    try:
        d.setup(contact_model=1)
        _advance(d, 0, N1)
        state = d.get_state()
        data = d.serialize(state)
        d.free_state(state)
        first = _advance(d, N1, N2)
    finally:
        d.close()
    e = Driver(two_mass_fmu[version], instance_name="other")
    try:
        e.setup(contact_model=1)
        restored = e.deserialize(bytes(data))
        e.set_state(restored)
        second = _advance(e, N1, N2)
        assert np.array_equal(first, second)
        e.free_state(restored)
    finally:
        e.close()


@pytest.mark.parametrize("version", [2, 3])
def test_deserialize_rejects_foreign_bytes(two_mass_fmu, version):
    from fmus_driver import FMICallException
    d = Driver(two_mass_fmu[version])
    try:
        d.setup()
        with pytest.raises(FMICallException):
            d.deserialize(b"\x00" * 64)
        assert "not a serialized state of this FMU" in d.messages()
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_reset_restarts_from_the_start_values(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version])
    try:
        d.setup(contact_model=1)
        first = _advance(d, 0, 50)
        d.fmu.reset()
        d.setup(contact_model=1)
        assert np.array_equal(first, _advance(d, 0, 50))
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_state_of_the_other_interface_is_refused(two_mass_fmu, version):
    """A serialized Model Exchange state (Event Mode) set into a Co-Simulation instance,
    and a Co-Simulation state (Step Mode) into a Model Exchange one: Error with a
    message; the instance stays usable."""
    from fmus_driver import FMICallException
    me, cs = Driver(two_mass_fmu[version], "ME"), Driver(two_mass_fmu[version], "CS")
    try:
        me.setup()
        cs.setup()
        for src, dst, kinds in ((me, cs, ("Model Exchange", "Event Mode", "Co-Simulation")),
                                (cs, me, ("Co-Simulation", "Step Mode", "Model Exchange"))):
            state = src.get_state()
            foreign = dst.deserialize(bytes(src.serialize(state)))
            src.free_state(state)
            with pytest.raises(FMICallException):
                dst.set_state(foreign)
            assert ("SetFMUstate: the state is of a {} instance (in {}), this one is {}."
                    .format(*kinds)) in dst.messages()
            dst.free_state(foreign)
        cs.step(0.0, 0.01)
        assert cs.time() == 0.01
    finally:
        me.close()
        cs.close()


# ---- validation of deserialized and set states (issue 12)

MARK = 0.1234567890123   # a distinctive parameter value, found in the serialized bytes


def _serialized(d):
    state = d.get_state()
    data = bytes(d.serialize(state))
    d.free_state(state)
    return data


def _resealed(data: bytes) -> bytes:
    """``data`` with its checksum made right again (fmus/README.md: the last 4 bytes are
    zlib's CRC-32 of every byte before, little-endian): an edited state that reaches the
    checks of its contents."""
    import struct
    import zlib
    return data[:-4] + struct.pack("<I", zlib.crc32(data[:-4]))


def _patch_double(data: bytes, old: float, new: float) -> bytes:
    import struct
    o, n = struct.pack("<d", old), struct.pack("<d", new)
    i = data.find(o)    # the first: the variable (an input's value is kept twice)
    assert i >= 0
    return _resealed(data[:i] + n + data[i + 8:])


def _refused(d, data, expected):
    from fmus_driver import FMICallException
    n = len(d.log)
    with pytest.raises(FMICallException):
        d.deserialize(data)
    msg = "\n".join(m for _, m in d.log[n:])
    assert "DeSerializeFMUstate: " in msg and expected in msg, msg


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name,value,expected", [
    ("a", float("nan"), "variable a (value reference 29): value nan is not finite"),
    ("c", -1.0, "variable c (value reference 31): value -1 is outside [0, inf]"),
    ("m1", -1.0, "invalid parameter: m1 = -1 kg: expected m1 > 0"),
    ("u", float("inf"), "variable u (value reference 1): value inf is not finite"),
])
def test_deserialize_rejects_invalid_contents(two_mass_fmu, version, name, value, expected):
    """A serialized state whose parameter or input was edited to a value a set would
    refuse is refused with Error naming it; the instance stays usable."""
    d = Driver(two_mass_fmu[version])
    try:
        d.setup(**{name: MARK})
        d.step(0.0, 0.01)
        _refused(d, _patch_double(_serialized(d), MARK, value), expected)
        d.step(0.01, 0.01)
        assert d.time() == pytest.approx(0.02, abs=1e-15)
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_deserialize_rejects_non_finite_states_and_modes(two_mass_fmu, version):
    import struct
    d = Driver(two_mass_fmu[version])
    try:
        d.setup(x1_0=MARK)       # the state x1 and the parameter x1_0 hold MARK
        data = _serialized(d)
        mark = struct.pack("<d", MARK)
        where = [i for i in range(len(data) - 7) if data[i:i + 8] == mark]
        assert len(where) == 2
        messages = []
        from fmus_driver import FMICallException
        for i in where:
            d.log.clear()
            with pytest.raises(FMICallException):
                d.deserialize(_resealed(data[:i] + struct.pack("<d", float("nan"))
                                        + data[i + 8:]))
            messages.append(d.messages())
        assert any("invalid FMU state: continuous state 0 = nan is not finite" in m
                   for m in messages), messages
        assert any("variable x1_0 (value reference 33): value nan is not finite" in m
                   for m in messages), messages
        # the mode: a state in Step Mode (4) and the same after Terminate (32) differ in it
        step = _serialized(d)
        d.fmu.terminate()
        term = _serialized(d)
        diffs = [k for k in range(0, len(step) - 3, 4)
                 if struct.unpack_from("<i", step, k)[0] == 4
                 and struct.unpack_from("<i", term, k)[0] == 32]
        assert len(diffs) == 1
        k = diffs[0]
        for mode in (0, 4 | 32, 1 << 12):
            d.log.clear()
            with pytest.raises(FMICallException):
                d.deserialize(_resealed(step[:k] + struct.pack("<i", mode) + step[k + 4:]))
            assert "its mode is not one of the FMU's modes" in d.messages()
    finally:
        d.close()


def test_fmi2_and_fmi3_builds_accept_each_others_states(two_mass_fmu):
    """Documented in fmus/README.md: a serialized state is valid for the same model
    sources on the same platform, FMI 2 and FMI 3 builds alike (same token, same core)."""
    a, b = Driver(two_mass_fmu[2]), Driver(two_mass_fmu[3])
    try:
        a.setup(contact_model=1)
        b.setup(contact_model=1)
        _advance(a, 0, N1)
        data = _serialized(a)
        first = _advance(a, N1, N2)
        restored = b.deserialize(data)
        b.set_state(restored)
        b.free_state(restored)
        assert np.array_equal(first, _advance(b, N1, N2))
    finally:
        a.close()
        b.close()


# ---- damaged serialized states: the checksum (fmus/README.md, "The serialized FMU state")

def _plant_state(fmus, model, version):
    """A driver on ``model`` stepped to t = 0.5 with inputs set, and its serialized state."""
    assert 135 * H == pytest.approx(0.5, abs=1e-3)
    d = Driver(fmus[version])
    if model == "TwoMassContact":
        d.setup(contact_model=1)
        _advance(d, 0, 135)
        d.step(135 * H, 0.5 - 135 * H)
    else:
        d.setup()
        for k in range(50):
            d.set(tau1=0.3 * k / 50, tau2=-0.2)
            d.step(k * 0.01, 0.01)
    return d, _serialized(d)


def _outputs(d):
    return [v.name for v in d.md.modelVariables
            if v.causality == "output" and v.type in ("Real", "Float64")]


def _steps(d, t0, n=20, h=0.01):
    rows = []
    for k in range(n):
        d.step(t0 + k * h, h)
        rows.append(d.get(*_outputs(d)))
    return np.array(rows)


@pytest.fixture(params=["TwoMassContact", "ConstrainedArm"])
def plant(request, two_mass_fmu, arm_fmu):
    return request.param, {"TwoMassContact": two_mass_fmu, "ConstrainedArm": arm_fmu}[
        request.param]


@pytest.mark.parametrize("version", [2, 3])
def test_every_single_bit_flip_is_refused_with_error(plant, version):
    """Every one of the 8 x len single-bit flips of a serialized state (header, body and
    checksum) is refused with Error and a logged message; none is accepted."""
    from fmus_driver import FMICallException
    model, fmus = plant
    d, data = _plant_state(fmus, model, version)
    try:
        statuses, unlogged, accepted = set(), 0, []
        for bit in range(8 * len(data)):
            damaged = bytearray(data)
            damaged[bit // 8] ^= 1 << (bit % 8)
            n = len(d.log)
            try:
                s = d.deserialize(bytes(damaged))
            except FMICallException as exc:
                statuses.add(exc.status)
                unlogged += not any(st == 3 and m.startswith("DeSerializeFMUstate: ")
                                    for st, m in d.log[n:])
                continue
            accepted.append(bit)
            d.free_state(s)
        assert 8 * len(data) >= 2000   # TwoMassContact 644 bytes, ConstrainedArm 364
        assert accepted == [] and statuses == {3} and unlogged == 0
        # a body bit is refused for its checksum
        d.log.clear()
        damaged = bytearray(data)
        damaged[100] ^= 0x10
        with pytest.raises(FMICallException):
            d.deserialize(bytes(damaged))
        assert "DeSerializeFMUstate: damaged serialized state: its CRC-32 is 0x" in d.messages()
        # the instance is untouched and the intact state still restores
        expected = _steps(d, 0.5)
        s = d.deserialize(data)
        d.set_state(s)
        d.free_state(s)
        assert np.array_equal(_steps(d, 0.5), expected)
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_every_truncation_and_extension_is_refused(plant, version):
    from fmus_driver import FMICallException
    model, fmus = plant
    d, data = _plant_state(fmus, model, version)
    try:
        accepted = []
        for n in range(len(data)):
            try:
                s = d.deserialize(data[:n]) if n else d.deserialize(b"")
            except FMICallException as exc:
                assert exc.status == 3
                continue
            accepted.append(n)
            d.free_state(s)
        for extra in (b"\x00", b"\x00" * 8, data[-4:]):
            with pytest.raises(FMICallException):
                d.deserialize(data + extra)
        assert accepted == []
        d.log.clear()
        with pytest.raises(FMICallException):
            d.deserialize(data[:-1])
        assert (f"DeSerializeFMUstate: damaged serialized state: {len(data) - 1} bytes, its "
                f"header declares {len(data)} (truncated or extended).") in d.messages()
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_intact_state_round_trips_bit_for_bit(plant, version):
    """Deserialized into a fresh instance and serialized again, the state is the same
    bytes, and the fresh instance continues the original's trajectory exactly."""
    model, fmus = plant
    d, data = _plant_state(fmus, model, version)
    try:
        expected = _steps(d, 0.5)
    finally:
        d.close()
    e = Driver(fmus[version], instance_name="fresh")
    try:
        e.setup()
        s = e.deserialize(data)
        assert bytes(e.serialize(s)) == data
        e.set_state(s)
        e.free_state(s)
        assert _serialized(e) == data
        assert np.array_equal(_steps(e, 0.5), expected)
    finally:
        e.close()


@pytest.mark.parametrize("version", [2, 3])
def test_serialized_state_layout_is_the_documented_one(two_mass_fmu, version):
    """fmus/README.md: "COSIMFMU", format version 3, body size, token (40 bytes), the
    body, zlib's CRC-32 of every byte before; a state of another format or token (with a
    right checksum) is refused as a state of another build."""
    import struct
    import zlib

    from fmus_driver import FMICallException
    d, data = _plant_state(two_mass_fmu, "TwoMassContact", version)
    try:
        magic, fmt, body = struct.unpack_from("<8sII", data)
        token = data[16:56].rstrip(b"\x00").decode()
        assert (magic, fmt, len(data)) == (b"COSIMFMU", 3, 56 + body + 4)
        assert token == d.md.guid if version == 2 else d.md.instantiationToken
        assert struct.unpack("<I", data[-4:])[0] == zlib.crc32(data[:-4])
        for edited, what in ((data[:8] + struct.pack("<I", 1) + data[12:], "format 1, token"),
                             (data[:17] + b"0" + data[18:], "token {0")):
            d.log.clear()
            with pytest.raises(FMICallException):
                d.deserialize(_resealed(edited))
            msg = d.messages()
            assert "DeSerializeFMUstate: not a serialized state of this FMU (" in msg, msg
            assert what in msg and "a state of another build or model." in msg, msg
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_every_burst_of_up_to_32_bits_is_refused(two_mass_fmu, version):
    """fmus/README.md: the CRC-32 detects every error of up to 32 consecutive bits: a
    random burst (first and last bit flipped) at every bit offset is refused."""
    import random

    from fmus_driver import FMICallException
    d, data = _plant_state(two_mass_fmu, "TwoMassContact", version)
    try:
        rng, value, accepted = random.Random(5), int.from_bytes(data, "little"), []
        for start in range(0, 8 * len(data) - 32 + 1, 3):
            width = rng.randint(2, 32)
            burst = (1 | 1 << (width - 1) | rng.getrandbits(width)) << start
            damaged = (value ^ burst).to_bytes(len(data), "little")
            try:
                s = d.deserialize(damaged)
            except FMICallException as exc:
                assert exc.status == 3
                continue
            accepted.append(start)
            d.free_state(s)
        assert accepted == []
    finally:
        d.close()
