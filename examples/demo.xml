<?xml version="1.0" encoding="utf-8"?>
<!-- The script `animatron demo` plays: a greeting, then the expressions of
     the seed paper (Mancini et al., "Expressive avatars in MPEG-4", §5.3):
     the fear category scaled by activation (worried, afraid, terrified),
     depressed between fear and sadness, suspicious between anger and
     disgust, and the archetypes they are made from.
     Try it alone: animatron synth examples/demo.xml -o demo.fap (add the bap option for the head). -->
<APML>
  <turn-allocation type="take">
    <performative type="greet">
      <theme>Hello, I am <emphasis x-pitchaccent="Hstar">Animatron</emphasis>.</theme>
    </performative>
    <affect type="joy" intensity="0.8">
      <rheme>I am so <emphasis>glad</emphasis> to see you.<boundary type="LL"/></rheme>
    </affect>
    <affect type="worried">
      <rheme>When I am worried,</rheme>
    </affect>
    <affect type="afraid">
      <rheme>afraid,</rheme>
    </affect>
    <affect type="terrified">
      <rheme>or <emphasis level="high">terrified</emphasis>,<boundary type="L"/></rheme>
    </affect>
    <performative type="inform">
      <rheme>my face shows fear at three strengths.<boundary type="LL"/></rheme>
    </performative>
    <affect type="sad">
      <rheme>Sadness and fear</rheme>
    </affect>
    <affect type="depressed">
      <rheme>blend into depression.<boundary type="LL"/></rheme>
    </affect>
    <affect type="angry">
      <rheme>Anger and disgust</rheme>
    </affect>
    <affect type="suspicious">
      <rheme>make me suspicious.<boundary type="LL"/></rheme>
    </affect>
    <affect type="disgusted">
      <rheme>Disgust,</rheme>
    </affect>
    <affect type="surprised">
      <rheme>and <emphasis>surprise</emphasis>!<boundary type="LH"/></rheme>
    </affect>
  </turn-allocation>
</APML>
