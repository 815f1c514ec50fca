<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T01:40:52.367190+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/main/networks/bottleneck/bottleneck.nod.xml"/>
        <edge-files value="/work/main/networks/bottleneck/bottleneck.edg.xml"/>
        <connection-files value="/work/main/networks/bottleneck/bottleneck.con.xml"/>
    </input>

    <output>
        <output-file value="/work/main/networks/bottleneck/bottleneck.net.xml.tmp.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,300.00,0.00" origBoundary="0.00,-7.00,300.00,7.00" projParameter="!"/>

    <edge id=":taper_0" function="internal">
        <lane id=":taper_0_0" index="0" speed="13.89" length="30.30" width="3.50" shape="100.00,-5.25 110.41,-4.43 118.84,-2.62 125.34,-0.82 130.00,0.00"/>
        <lane id=":taper_0_1" index="1" speed="13.89" length="30.30" width="3.50" shape="100.00,-1.75 130.00,0.00"/>
        <lane id=":taper_0_2" index="2" speed="13.89" length="30.30" width="3.50" shape="100.00,1.75 130.00,0.00"/>
        <lane id=":taper_0_3" index="3" speed="13.89" length="30.30" width="3.50" shape="100.00,5.25 110.41,4.43 118.84,2.62 125.34,0.82 130.00,0.00"/>
    </edge>
    <edge id=":widen_0" function="internal">
        <lane id=":widen_0_0" index="0" speed="13.89" length="30.30" width="3.50" shape="170.00,0.00 174.66,-0.82 181.16,-2.62 189.59,-4.43 200.00,-5.25"/>
        <lane id=":widen_0_1" index="1" speed="13.89" length="30.30" width="3.50" shape="170.00,0.00 200.00,-1.75"/>
        <lane id=":widen_0_2" index="2" speed="13.89" length="30.30" width="3.50" shape="170.00,0.00 200.00,1.75"/>
        <lane id=":widen_0_3" index="3" speed="13.89" length="30.30" width="3.50" shape="170.00,0.00 174.66,0.82 181.16,2.62 189.59,4.43 200.00,5.25"/>
    </edge>

    <edge id="in" from="west" to="taper" priority="-1" spreadType="center">
        <lane id="in_0" index="0" speed="13.89" length="100.00" width="3.50" shape="0.00,-5.25 100.00,-5.25"/>
        <lane id="in_1" index="1" speed="13.89" length="100.00" width="3.50" shape="0.00,-1.75 100.00,-1.75"/>
        <lane id="in_2" index="2" speed="13.89" length="100.00" width="3.50" shape="0.00,1.75 100.00,1.75"/>
        <lane id="in_3" index="3" speed="13.89" length="100.00" width="3.50" shape="0.00,5.25 100.00,5.25"/>
    </edge>
    <edge id="neck" from="taper" to="widen" priority="-1" spreadType="center">
        <lane id="neck_0" index="0" speed="13.89" length="40.00" width="3.50" shape="130.00,0.00 170.00,0.00"/>
    </edge>
    <edge id="out" from="widen" to="east" priority="-1" spreadType="center">
        <lane id="out_0" index="0" speed="13.89" length="100.00" width="3.50" shape="200.00,-5.25 300.00,-5.25"/>
        <lane id="out_1" index="1" speed="13.89" length="100.00" width="3.50" shape="200.00,-1.75 300.00,-1.75"/>
        <lane id="out_2" index="2" speed="13.89" length="100.00" width="3.50" shape="200.00,1.75 300.00,1.75"/>
        <lane id="out_3" index="3" speed="13.89" length="100.00" width="3.50" shape="200.00,5.25 300.00,5.25"/>
    </edge>

    <junction id="east" type="dead_end" x="300.00" y="0.00" incLanes="out_0 out_1 out_2 out_3" intLanes="" shape="300.00,-7.00 300.00,7.00"/>
    <junction id="taper" type="zipper" x="115.00" y="0.00" incLanes="in_0 in_1 in_2 in_3" intLanes=":taper_0_0 :taper_0_1 :taper_0_2 :taper_0_3" shape="100.00,-7.00 130.00,-1.75 130.00,1.75 100.00,7.00" customShape="1">
        <request index="0" response="1110" foes="1110" cont="0"/>
        <request index="1" response="1101" foes="1101" cont="0"/>
        <request index="2" response="1011" foes="1011" cont="0"/>
        <request index="3" response="0111" foes="0111" cont="0"/>
    </junction>
    <junction id="west" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,7.00 0.00,-7.00"/>
    <junction id="widen" type="priority" x="185.00" y="0.00" incLanes="neck_0" intLanes=":widen_0_0 :widen_0_1 :widen_0_2 :widen_0_3" shape="170.00,-1.75 200.00,-7.00 200.00,7.00 170.00,1.75" customShape="1">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>

    <connection from="in" to="neck" fromLane="0" toLane="0" via=":taper_0_0" dir="s" state="Z"/>
    <connection from="in" to="neck" fromLane="1" toLane="0" via=":taper_0_1" dir="s" state="Z"/>
    <connection from="in" to="neck" fromLane="2" toLane="0" via=":taper_0_2" dir="s" state="Z"/>
    <connection from="in" to="neck" fromLane="3" toLane="0" via=":taper_0_3" dir="s" state="Z"/>
    <connection from="neck" to="out" fromLane="0" toLane="0" via=":widen_0_0" dir="s" state="M"/>
    <connection from="neck" to="out" fromLane="0" toLane="1" via=":widen_0_1" dir="s" state="M"/>
    <connection from="neck" to="out" fromLane="0" toLane="2" via=":widen_0_2" dir="s" state="M"/>
    <connection from="neck" to="out" fromLane="0" toLane="3" via=":widen_0_3" dir="s" state="M"/>

    <connection from=":taper_0" to="neck" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":taper_0" to="neck" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from=":taper_0" to="neck" fromLane="2" toLane="0" dir="s" state="M"/>
    <connection from=":taper_0" to="neck" fromLane="3" toLane="0" dir="s" state="M"/>
    <connection from=":widen_0" to="out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":widen_0" to="out" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":widen_0" to="out" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":widen_0" to="out" fromLane="3" toLane="3" dir="s" state="M"/>

</net>
