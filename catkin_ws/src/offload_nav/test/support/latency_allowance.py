"""What the graph tests allow on top of the link's modelled latency."""

# ROS's own transport and scheduling on top of the link's modelled delay: serialising, sending and
# deserialising a 20000-beam scan (80 kB) in Python takes 5-10 ms on a loaded core (the codec sends it
# as 45 kB), a fresh clone's first runs can add 15-17 ms over the model for a 720-beam scan, and /clock
# reaches each process every 5 ms at 200 Hz steps. A single message held up by the host's scheduler can
# be much later still, so link.test checks medians. A link
# without its modelled delay still fails: the 20000-beam scan's model is ~50 ms, its lower bound
# 0.8 x 50 - 20 = 20 ms.
TRANSPORT_ALLOWANCE = 0.02
