<?xml version="1.0" encoding="utf-8"?>
<!-- Greta's FML-APML: the speech with time markers, pitch accents and
     boundaries, then FML tags that name their span by markers
     (s1:tm3, or s1:tm3+0.5 for half a second after it).
     animatron synth examples/welcome-fml.xml -o welcome.fap
     With word and phoneme times: add the timing option with welcome-fml.timing -->
<fml-apml>
  <bml>
    <speech id="s1" start="0.0" language="english" voice="synth" type="SAPI4" text="">
      <tm id="tm1"/>Welcome
      <tm id="tm2"/>to
      <tm id="tm3"/>the
      <tm id="tm4"/>workshop.
      <tm id="tm5"/>I
      <tm id="tm6"/>am
      <tm id="tm7"/>really
      <tm id="tm8"/>glad
      <tm id="tm9"/>you
      <tm id="tm10"/>came.
      <tm id="tm11"/>
      <pitchaccent id="pa1" type="Hstar" level="medium" importance="1" start="s1:tm1" end="s1:tm2"/>
      <pitchaccent id="pa2" type="Hstar" level="medium" importance="0.8" start="s1:tm8" end="s1:tm9"/>
      <boundary id="b1" type="LL" start="s1:tm5" end="s1:tm5"/>
      <boundary id="b2" type="LL" start="s1:tm11" end="s1:tm11"/>
    </speech>
  </bml>
  <fml>
    <performative id="p1" type="greet" start="s1:tm1" end="s1:tm5" importance="1.0"/>
    <theme id="th1" start="s1:tm1" end="s1:tm5" importance="1.0"/>
    <rheme id="rh1" start="s1:tm5" end="s1:tm11" importance="1.0"/>
    <emotion id="e1" type="joy" regulation="felt" start="s1:tm5" end="s1:tm11+0.5" intensity="0.7" importance="1.0"/>
    <emphasis id="em1" type="high" start="s1:tm7" end="s1:tm8" importance="1.0"/>
    <certainty id="c1" type="certain" start="s1:tm7" end="s1:tm11" importance="0.5"/>
    <turntaking id="tt1" type="give" start="s1:tm10" end="s1:tm11" importance="1.0"/>
  </fml>
</fml-apml>
