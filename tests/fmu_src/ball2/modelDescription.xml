<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ball2" guid="{6f1d3c2e-8a4b-4e7f-9c15-3b2a7d8e4f01}"
  description="legcosim test FMU, Model Exchange only: a bouncing ball with a state event (the bounce), a time event (a kick at t_kick), a step event (at the first integrator step after t_step) and an input acceleration (tests/fmu_src/common/ball.h)"
  generationTool="hand-written (legcosim tests/fmu_src)" variableNamingConvention="flat" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="ball2"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="h" valueReference="1" causality="output" variability="continuous" initial="calculated" description="height of the ball"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated"><Real unit="m/s" derivative="2"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" description="velocity of the ball"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated"><Real unit="m/s2" derivative="4"/></ScalarVariable>
    <ScalarVariable name="g" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="gravity"><Real start="-9.81" unit="m/s2"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="coefficient of restitution"><Real start="0.7" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="v_min" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="speed below which the ball rests"><Real start="0.1" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="h0" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="initial height"><Real start="1" unit="m"/></ScalarVariable>
    <ScalarVariable name="v0" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="initial velocity"><Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="t_kick" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="time of the kick (a time event)"><Real start="1.5" unit="s"/></ScalarVariable>
    <ScalarVariable name="dv_kick" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="velocity the kick adds"><Real start="3" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="a" valueReference="12" causality="input" variability="continuous" description="acceleration added to g"><Real start="0" unit="m/s2"/></ScalarVariable>
    <ScalarVariable name="bounces" valueReference="13" causality="output" variability="discrete" initial="calculated" description="number of bounces so far"><Real/></ScalarVariable>
    <ScalarVariable name="t_bounce" valueReference="14" causality="output" variability="discrete" initial="calculated" description="time of the last bounce (-1: none yet)"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="t_step" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="the first completed integrator step at or after it asks for event mode"><Real start="1.995" unit="s"/></ScalarVariable>
    <ScalarVariable name="t_step_event" valueReference="16" causality="output" variability="discrete" initial="calculated" description="time of the step event (-1: none yet)"><Real unit="s"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="17" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="4"/>
      <Unknown index="5" dependencies="13"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2" dependencies="9"/>
      <Unknown index="3" dependencies="10"/>
      <Unknown index="4" dependencies="10"/>
      <Unknown index="5" dependencies="6 13"/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="17" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
