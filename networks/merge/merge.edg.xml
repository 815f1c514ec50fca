<?xml version="1.0" encoding="UTF-8"?>
<!-- The ramp runs north, then bends along a cubic Bezier curve (sampled in `shape`) to meet the main road at about 19 degrees. -->
<edges>
    <edge id="main_in"  from="main_start" to="junction" numLanes="3" speed="13.89" width="3.5" priority="2"/>
    <edge id="ramp"     from="ramp_start" to="junction" numLanes="2" speed="13.89" width="3.5" priority="1"
          shape="20.0,-100.0 20.0,-60.0 20.4,-54.1 21.7,-48.5 23.7,-43.2 26.5,-38.2 29.8,-33.6 33.8,-29.4 38.3,-25.5 43.2,-22.0 48.5,-19.1 54.1,-16.5 60.0,-14.5"/>
    <edge id="main_out" from="junction" to="main_end" numLanes="3" speed="13.89" width="3.5" priority="2"/>
</edges>
