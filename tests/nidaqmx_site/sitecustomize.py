"""Puts the NI-DAQmx card double (tests/nidaqmx_double.py) under nidaqmx in a whole ``ilcrun``
process: the hardware how-to's commands run against it in the test suite.

Active only when ``ILCRUN_CARD_DOUBLE`` names the simulated rig profile behind the card
(e.g. ``lee2008-12bit``) and this folder is on PYTHONPATH; nothing else ever imports it.
"""

import os
import sys

if os.environ.get("ILCRUN_CARD_DOUBLE"):
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    import nidaqmx.utils
    from nidaqmx_double import CardDouble

    from ilcrun.drivers.profile import load_profile

    _sim, _ = load_profile(os.environ["ILCRUN_CARD_DOUBLE"])
    _card = CardDouble(_sim, noise_seed=int(os.environ.get("ILCRUN_CARD_NOISE_SEED", "1")))
    nidaqmx.utils._select_interpreter = lambda grpc_options=None, interpreter=None: _card
