<?xml version="1.0" encoding="UTF-8"?>
<!-- Bottleneck: a 4-lane road tapers over 30 m to one lane, stays single-lane for 40 m and widens again.
     No traffic lights: the narrowing junction is a zipper merge, the widening one a priority node.
     The explicit junction shapes make the tapers 30 m long instead of netconvert's default few metres. -->
<nodes>
    <node id="west"  x="0.0"   y="0.0" type="dead_end"/>
    <node id="taper" x="115.0" y="0.0" type="zipper"   shape="100.0,-7.0 130.0,-1.75 130.0,1.75 100.0,7.0"/>
    <node id="widen" x="185.0" y="0.0" type="priority" shape="170.0,-1.75 200.0,-7.0 200.0,7.0 170.0,1.75"/>
    <node id="east"  x="300.0" y="0.0" type="dead_end"/>
</nodes>
