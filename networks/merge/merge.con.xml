<?xml version="1.0" encoding="UTF-8"?>
<!-- Five global paths: main lanes keep their lane, ramp lanes merge into the two right-hand main lanes. -->
<connections>
    <connection from="main_in" to="main_out" fromLane="0" toLane="0"/>
    <connection from="main_in" to="main_out" fromLane="1" toLane="1"/>
    <connection from="main_in" to="main_out" fromLane="2" toLane="2"/>
    <connection from="ramp" to="main_out" fromLane="0" toLane="0"/>
    <connection from="ramp" to="main_out" fromLane="1" toLane="1"/>
</connections>
