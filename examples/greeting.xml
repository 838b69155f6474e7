<?xml version="1.0" encoding="utf-8"?>
<!-- A short APML turn (De Carolis, Pelachaud, Poggi & Steedman 2004): the
     communicative functions wrap the words they go with.
     animatron synth examples/greeting.xml -o greeting.fap -->
<APML>
  <turn-allocation type="take">
    <performative type="greet">
      <theme>Good morning, <emphasis x-pitchaccent="Hstar">Angela</emphasis>.</theme>
    </performative>
    <performative type="inform">
      <rheme>It is <emphasis x-pitchaccent="Hstar">so</emphasis> good to see you again.<boundary type="LL"/></rheme>
    </performative>
    <affect type="sorry-for" intensity="0.8">
      <performative type="inform">
        <rheme>I was <emphasis x-pitchaccent="Hstar" level="medium">very</emphasis> sorry to hear about the flood.<boundary type="LL"/></rheme>
      </performative>
    </affect>
    <performative type="ask">
      <rheme>Is your house <emphasis x-pitchaccent="LplusHstar">safe</emphasis> now?<boundary type="LH"/></rheme>
    </performative>
  </turn-allocation>
</APML>
