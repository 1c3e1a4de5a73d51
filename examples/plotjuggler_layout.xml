<?xml version='1.0' encoding='UTF-8'?>
<!-- capskin live view for PlotJuggler: the UDP Server streaming plugin, port 9870, protocol json,
     "use field as timestamp if available" = timestamp. Series of the demo's sensors link1, link2
     (capskin run with the demo scenario and UDP on, or capskin replay of a recording with play
     and UDP on; README.md); for other sensor names replace link1/link2. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="capskin" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.250000;0.250000;0.250000;0.250000" count="4">
      <DockArea name="...">
       <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
        <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
        <limitY/>
        <curve name="/sensors/link1/c" color="#1f77b4"/>
        <curve name="/sensors/link1/base" color="#ff7f0e"/>
        <curve name="/reference_update/link1/new_pf" color="#2ca02c"/>
       </plot>
      </DockArea>
      <DockArea name="...">
       <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
        <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
        <limitY min="-0.1" max="1.1"/>
        <curve name="/sensors/link1/proximity" color="#1f77b4"/>
        <curve name="/sensors/link1/contact" color="#ff7f0e"/>
        <curve name="/sensors/link1/degraded" color="#2ca02c"/>
       </plot>
      </DockArea>
      <DockArea name="...">
       <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
        <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
        <limitY/>
        <curve name="/sensors/link2/c" color="#1f77b4"/>
        <curve name="/sensors/link2/base" color="#ff7f0e"/>
        <curve name="/reference_update/link2/new_pf" color="#2ca02c"/>
       </plot>
      </DockArea>
      <DockArea name="...">
       <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
        <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
        <limitY min="-0.1" max="1.1"/>
        <curve name="/sensors/link2/proximity" color="#1f77b4"/>
        <curve name="/sensors/link2/contact" color="#ff7f0e"/>
        <curve name="/sensors/link2/degraded" color="#2ca02c"/>
       </plot>
      </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <previouslyLoaded_Streamer name="UDP Server"/>
</root>
