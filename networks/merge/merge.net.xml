<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T01:49:13.087577+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/main/networks/merge/merge.nod.xml"/>
        <edge-files value="/work/main/networks/merge/merge.edg.xml"/>
        <connection-files value="/work/main/networks/merge/merge.con.xml"/>
    </input>

    <output>
        <output-file value="/work/main/networks/merge/merge.net.xml.tmp.xml"/>
    </output>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,100.00" convBoundary="0.00,0.00,120.00,100.00" origBoundary="0.00,-100.00,120.00,0.00" projParameter="!"/>

    <edge id=":junction_0" function="internal">
        <lane id=":junction_0_0" index="0" speed="13.89" length="38.30" width="3.50" shape="61.69,80.53 69.18,83.56 77.57,87.09 87.00,90.03 97.60,91.25"/>
        <lane id=":junction_0_1" index="1" speed="13.89" length="38.30" width="3.50" shape="60.56,83.84 68.24,86.90 77.01,90.50 86.82,93.50 97.60,94.75"/>
    </edge>
    <edge id=":junction_2" function="internal">
        <lane id=":junction_2_0" index="0" speed="13.89" length="29.80" width="3.50" shape="67.80,91.25 97.60,91.25"/>
        <lane id=":junction_2_1" index="1" speed="13.89" length="29.80" width="3.50" shape="67.80,94.75 97.60,94.75"/>
        <lane id=":junction_2_2" index="2" speed="13.89" length="29.80" width="3.50" shape="67.80,98.25 97.60,98.25"/>
    </edge>

    <edge id="main_in" from="main_start" to="junction" priority="2">
        <lane id="main_in_0" index="0" speed="13.89" length="67.80" width="3.50" shape="0.00,91.25 67.80,91.25"/>
        <lane id="main_in_1" index="1" speed="13.89" length="67.80" width="3.50" shape="0.00,94.75 67.80,94.75"/>
        <lane id="main_in_2" index="2" speed="13.89" length="67.80" width="3.50" shape="0.00,98.25 67.80,98.25"/>
    </edge>
    <edge id="main_out" from="junction" to="main_end" priority="2">
        <lane id="main_out_0" index="0" speed="13.89" length="22.40" width="3.50" shape="97.60,91.25 120.00,91.25"/>
        <lane id="main_out_1" index="1" speed="13.89" length="22.40" width="3.50" shape="97.60,94.75 120.00,94.75"/>
        <lane id="main_out_2" index="2" speed="13.89" length="22.40" width="3.50" shape="97.60,98.25 120.00,98.25"/>
    </edge>
    <edge id="ramp" from="ramp_start" to="junction" priority="1" shape="20.00,0.00 20.00,40.00 20.40,45.90 21.70,51.50 23.70,56.80 26.50,61.80 29.80,66.40 33.80,70.60 38.30,74.50 43.20,78.00 48.50,80.90 54.10,83.50 60.00,85.50">
        <lane id="ramp_0" index="0" speed="13.89" length="100.58" width="3.50" shape="25.25,-0.00 25.25,39.82 25.61,45.12 26.74,49.97 28.47,54.58 30.94,58.98 33.85,63.04 37.43,66.80 41.55,70.37 46.00,73.55 50.87,76.21 56.05,78.62 61.69,80.53"/>
        <lane id="ramp_1" index="1" speed="13.89" length="100.58" width="3.50" shape="21.75,0.00 21.75,39.94 22.14,45.64 23.38,50.99 25.29,56.06 27.98,60.86 31.15,65.28 35.01,69.33 39.38,73.12 44.13,76.52 49.29,79.34 54.75,81.87 60.56,83.84"/>
    </edge>

    <junction id="junction" type="priority" x="70.00" y="100.00" incLanes="ramp_0 ramp_1 main_in_0 main_in_1 main_in_2" intLanes=":junction_0_0 :junction_0_1 :junction_2_0 :junction_2_1 :junction_2_2" shape="97.60,100.00 97.60,89.50 89.79,89.12 84.12,88.06 79.56,86.41 75.08,84.26 69.65,81.72 62.25,78.87 60.00,85.50 63.49,86.72 66.11,87.72 67.85,88.50 68.71,89.06 68.69,89.39 67.80,89.50 67.80,100.00">
        <request index="0" response="11100" foes="11100" cont="0"/>
        <request index="1" response="11100" foes="11100" cont="0"/>
        <request index="2" response="00000" foes="00011" cont="0"/>
        <request index="3" response="00000" foes="00011" cont="0"/>
        <request index="4" response="00000" foes="00011" cont="0"/>
    </junction>
    <junction id="main_end" type="dead_end" x="120.00" y="100.00" incLanes="main_out_0 main_out_1 main_out_2" intLanes="" shape="120.00,89.50 120.00,100.00"/>
    <junction id="main_start" type="dead_end" x="0.00" y="100.00" incLanes="" intLanes="" shape="0.00,100.00 0.00,89.50"/>
    <junction id="ramp_start" type="dead_end" x="20.00" y="0.00" incLanes="" intLanes="" shape="20.00,0.00 27.00,-0.00"/>

    <connection from="main_in" to="main_out" fromLane="0" toLane="0" via=":junction_2_0" dir="s" state="M"/>
    <connection from="main_in" to="main_out" fromLane="1" toLane="1" via=":junction_2_1" dir="s" state="M"/>
    <connection from="main_in" to="main_out" fromLane="2" toLane="2" via=":junction_2_2" dir="s" state="M"/>
    <connection from="ramp" to="main_out" fromLane="0" toLane="0" via=":junction_0_0" dir="s" state="m"/>
    <connection from="ramp" to="main_out" fromLane="1" toLane="1" via=":junction_0_1" dir="s" state="m"/>

    <connection from=":junction_0" to="main_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":junction_0" to="main_out" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":junction_2" to="main_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":junction_2" to="main_out" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":junction_2" to="main_out" fromLane="2" toLane="2" dir="s" state="M"/>

</net>
