<?xml version="1.0" encoding="UTF-8"?>
<!-- Merge: a 3-lane main road (west to east) and a 2-lane on-ramp joining from the south. -->
<nodes>
    <node id="main_start" x="0.0"   y="0.0"    type="dead_end"/>
    <node id="ramp_start" x="20.0"  y="-100.0" type="dead_end"/>
    <node id="junction"   x="70.0"  y="0.0"    type="priority"/>
    <node id="main_end"   x="120.0" y="0.0"    type="dead_end"/>
</nodes>
