<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ball3" instantiationToken="{9a2c4e6b-1d3f-4b5a-8c7e-0f2d4b6a8c13}"
  description="legcosim test FMU, Model Exchange only: a bouncing ball with a state event (the bounce), a time event (a kick at t_kick), a step event (at the first integrator step after t_step) and an input acceleration (tests/fmu_src/common/ball.h)"
  generationTool="hand-written (legcosim tests/fmu_src)" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="ball3" needsCompletedIntegratorStep="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="h" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="m" description="height of the ball"/>
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated" unit="m/s" derivative="1"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m/s" description="velocity of the ball"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated" unit="m/s2" derivative="3"/>
    <Float64 name="g" valueReference="5" causality="parameter" variability="fixed" initial="exact" start="-9.81" unit="m/s2" description="gravity"/>
    <Float64 name="e" valueReference="6" causality="parameter" variability="fixed" initial="exact" start="0.7" min="0" max="1" description="coefficient of restitution"/>
    <Float64 name="v_min" valueReference="7" causality="parameter" variability="fixed" initial="exact" start="0.1" unit="m/s" description="speed below which the ball rests"/>
    <Float64 name="h0" valueReference="8" causality="parameter" variability="fixed" initial="exact" start="1" unit="m" description="initial height"/>
    <Float64 name="v0" valueReference="9" causality="parameter" variability="fixed" initial="exact" start="0" unit="m/s" description="initial velocity"/>
    <Float64 name="t_kick" valueReference="10" causality="parameter" variability="fixed" initial="exact" start="1.5" unit="s" description="time of the kick (a time event)"/>
    <Float64 name="dv_kick" valueReference="11" causality="parameter" variability="fixed" initial="exact" start="3" unit="m/s" description="velocity the kick adds"/>
    <Float64 name="a" valueReference="12" causality="input" variability="continuous" start="0" unit="m/s2" description="acceleration added to g"/>
    <Float64 name="bounces" valueReference="13" causality="output" variability="discrete" initial="calculated" description="number of bounces so far"/>
    <Float64 name="t_bounce" valueReference="14" causality="output" variability="discrete" initial="calculated" unit="s" description="time of the last bounce (-1: none yet)"/>
    <Float64 name="t_step" valueReference="15" causality="parameter" variability="fixed" initial="exact" start="1.995" unit="s" description="the first completed integrator step at or after it asks for event mode"/>
    <Float64 name="t_step_event" valueReference="16" causality="output" variability="discrete" initial="calculated" unit="s" description="time of the step event (-1: none yet)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="13" dependencies=""/>
    <Output valueReference="14" dependencies=""/>
    <Output valueReference="16" dependencies=""/>
    <ContinuousStateDerivative valueReference="2" dependencies="3"/>
    <ContinuousStateDerivative valueReference="4" dependencies="12"/>
    <InitialUnknown valueReference="1" dependencies="8"/>
    <InitialUnknown valueReference="2" dependencies="9"/>
    <InitialUnknown valueReference="3" dependencies="9"/>
    <InitialUnknown valueReference="4" dependencies="5 12"/>
    <InitialUnknown valueReference="13" dependencies=""/>
    <InitialUnknown valueReference="14" dependencies=""/>
    <InitialUnknown valueReference="16" dependencies=""/>
    <EventIndicator valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
