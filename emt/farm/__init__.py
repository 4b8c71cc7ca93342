"""Networks with devices: several converters on buses and branches, one EMT run, one
operating point, one linearisation of the whole.

Modules: :mod:`.description` (network scenario files), :mod:`.packing` (to the kernel's
arrays), :mod:`.kernel` (jitted right-hand side and RK4 loop; tones on fixed-voltage buses),
:mod:`.equilibrium` (steady state of the whole), :mod:`.linear` (state matrix, eigenvalues,
participation per device and per state group), :mod:`.simulation` (runs, an infinite-bus dip,
tones; runs of any length streamed in chunks to a sink of :mod:`emt.recording`, as
``apsam simulate --scenario NETWORK`` records them), :mod:`.terminal` (one device alone at its
network terminal: the scenario ``apsam sweep --device`` sweeps), :mod:`.network_port` (the
network seen from a set of device terminals: its exact multi-port MSD admittance and
impedance, ``apsam sweep --network-at ... --exact``, and the reduced network with its step
for a plan that :mod:`sweep.multiport` measures, ``apsam sweep --network-at``),
:mod:`.multiport_io` (its CSV), :mod:`.report` (the report of ``apsam linearize``).
"""
