<?xml version="1.0" encoding="UTF-8"?>
<!-- Every entry lane feeds the single neck lane; the neck fans out to every exit lane. -->
<connections>
    <connection from="in" to="neck" fromLane="0" toLane="0"/>
    <connection from="in" to="neck" fromLane="1" toLane="0"/>
    <connection from="in" to="neck" fromLane="2" toLane="0"/>
    <connection from="in" to="neck" fromLane="3" toLane="0"/>
    <connection from="neck" to="out" fromLane="0" toLane="0"/>
    <connection from="neck" to="out" fromLane="0" toLane="1"/>
    <connection from="neck" to="out" fromLane="0" toLane="2"/>
    <connection from="neck" to="out" fromLane="0" toLane="3"/>
</connections>
