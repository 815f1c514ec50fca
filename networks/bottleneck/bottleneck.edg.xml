<?xml version="1.0" encoding="UTF-8"?>
<!-- spreadType="center" keeps every edge centred on y=0, so the neck sits in the middle of the road. -->
<edges>
    <edge id="in"   from="west"  to="taper" numLanes="4" speed="13.89" width="3.5" spreadType="center"/>
    <edge id="neck" from="taper" to="widen" numLanes="1" speed="13.89" width="3.5" spreadType="center"/>
    <edge id="out"  from="widen" to="east"  numLanes="4" speed="13.89" width="3.5" spreadType="center"/>
</edges>
