<?xml version="1.0" encoding="utf-8"?>
<actor version="1">
  <castshadow/>
  <group><variant frequency="1" name="Base"><mesh>skeletal/horse_celtic.dae</mesh>
    <textures><texture file="skeletal/horse_brown.png" name="baseTex"/></textures></variant></group>
  <group><variant file="quadraped/horse/brown.xml" frequency="1.5" name="brown"/>
         <variant name="b2" frequency="0"/></group>
  <group><variant name="Idle"><animations>
    <animation file="quadraped/horse_walk.dae" name="Walk" speed="25" id="w1"/>
    <animation file="quadraped/horse_idle.dae" name="Idle" speed="1.5"/></animations></variant></group>
  <material>player_trans_spec.xml</material>
</actor>