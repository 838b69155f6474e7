<?xml version="1.0" encoding="utf-8"?>
<!-- Every APML tag animatron reads, each with the behaviour it gets:
     performative -> face and head movement from config/lexicon/behaviour.toml
     theme -> gaze aside at its start; rheme -> a small nod
     emphasis -> eyebrow raise and head nod (repetitivity repeats them)
     affect -> the emotion's expression over the words it wraps
     boundary -> a pause; raised brows when it ends high (LH, HH)
     certainty -> firm frown and nod, or raised inner brows and a tilt
     belief-relation, turn-allocation -> containers, no behaviour of their own
     animatron synth examples/all-tags.xml -o all.fap -->
<APML>
  <turn-allocation type="take">
    <performative type="greet">
      <theme>Hello <emphasis x-pitchaccent="Hstar" level="high">everyone</emphasis>,</theme>
    </performative>
    <belief-relation type="elaboration">
      <performative type="inform">
        <rheme>today we test the <emphasis x-pitchaccent="Hstar">new</emphasis> face.<boundary type="LL"/></rheme>
      </performative>
    </belief-relation>
    <affect type="joy">
      <rheme>It smiles when it is <emphasis>happy</emphasis>,</rheme>
    </affect>
    <affect type="terrified" intensity="0.9">
      <rheme>it screams when it is <emphasis level="high">afraid</emphasis>,<boundary type="L"/></rheme>
    </affect>
    <affect type="4.4@182.7" intensity="0.7">
      and it narrows its eyes when it is suspicious.<boundary type="LL"/>
    </affect>
    <certainty type="certain">
      <performative type="insist">This part works.</performative>
    </certainty>
    <certainty type="uncertain">
      <performative type="wonder">Will the rest work too?<boundary type="LH"/></performative>
    </certainty>
    <affect type="angry#1" intensity="0.6">
      <performative type="warn">Do not touch the wires.</performative>
    </affect>
  </turn-allocation>
</APML>
