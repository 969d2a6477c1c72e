"""A main expression for every library function, on the unit-square media
of ``helpers.make_medium`` (regions from coordinates: the default
environment's user sensors read 0)."""

SRC = "(< (vlen (coord)) 0.25)"
FAR = "(> (1st (coord)) 0.8)"

CALLS = {
    "broadcast": f"(broadcast {SRC} (mid))",
    "channel": f"(channel {SRC} {FAR} 0.2)",
    "cluster-to": f"(cluster-to {SRC})",
    "contour-field": f"(contour-field (distance-to {SRC}) 0.5)",
    "contour-field-stable": f"(contour-field-stable (distance-to {SRC}) 0.5)",
    "dilate": f"(dilate {SRC} 0.4)",
    "disperse": "(disperse)",
    "distance-to": f"(distance-to {SRC})",
    "distance": f"(distance {SRC} {FAR})",
    "dither": "(dither)",
    "elect-leader": "(elect-leader (mid))",
    "elect": "(elect)",
    "falling-edge": f"(falling-edge (< (vlen (coord)) (* 0.2 (- 3 (dt)))))",
    "flip": "(flip 0.5)",
    "flock-nav-grad": f"(flock-nav-grad (< (2nd (coord)) 0.5) {SRC})",
    "flock": "(flock (tup 1 0 0))",
    "grad-value": f"(grad-value {SRC} (mid))",
    "grad": "(grad (vlen (coord)))",
    "grad-finite": f"(grad-finite (distance-to {SRC}))",
    "gradcast": f"(gradcast {SRC} (mid))",
    "gradient": f"(gradient {SRC})",
    "nav-grad": f"(nav-grad (< (2nd (coord)) 0.5) {SRC})",
    "nav-grad-finite": f"(nav-grad-finite (< (2nd (coord)) 0.5) {SRC})",
    "rand-vec": "(rand-vec)",
    "search-and-rescue": f"(search-and-rescue (< (2nd (coord)) 0.3) {FAR} {SRC})",
    "share-distance-to": f"(share-distance-to (> (2nd (coord)) 0.3) {SRC})",
    "simple-distance-to": f"(simple-distance-to {SRC})",
    "stoplight": "(stoplight)",
    "timer": "(timer)",
    "yellow": f"(yellow {SRC})",
    "hop-distance-to": f"(hop-distance-to {SRC})",
    "hop-broadcast": f"(hop-broadcast {SRC} (mid))",
    "once-every": "(once-every 3)",
    "random-subset": "(random-subset 0.3)",
    "norm": "(norm 2 (coord))",
    "brownian": "(brownian)",
    "toDegrees": "(toDegrees (1st (coord)))",
    "toRadians": "(toRadians (1st (coord)))",
    "position-first": "(position-first 2 (tup 1 2 2))",
    "position-last": "(position-last (mid) (tup 1 2 2))",
}
